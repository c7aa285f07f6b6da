"""The fault matrix and the long soak (``companion soak``): real flights through ``sitl-bridge relay`` in lockstep.

:mod:`companion.soak._cells` flies one transfer per fault cell; :mod:`companion.soak._long` flies a moving-target
mission for a long time and samples the service's resources; :mod:`companion.soak._report` writes the table.
"""
