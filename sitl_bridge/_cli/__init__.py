"""The subcommands of ``sitl-bridge``, one module each (the layout of ``companion/_cli/``)."""
