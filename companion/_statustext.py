"""Long STATUSTEXT in MAVLink 2 chunks (pure): split ours, reassemble what others send, as PX4 does.

STATUSTEXT carries 50 characters; MAVLink 2 added ``id`` (non-zero for a message in several chunks) and
``chunk_seq`` (from 0). The receiving side here is PX4's, ``MavlinkStatustextHandler::should_publish_current``
(PX4-Autopilot ``src/modules/mavlink/MavlinkStatustextHandler.cpp``, commit 25ed6b6): chunks of one ``id`` are
appended in order; a gap appends ``"[ missing ... ]"``; the message is complete at the first chunk whose text is
shorter than 50 characters (it holds the NUL) or when the reassembled text fills PX4's ``log_message`` buffer
(127 bytes: 126 characters); a chunk of a new id while one is pending publishes the pending one with
``"[ missing ... ]"``. A single-chunk message (``id`` 0) keeps at most 49 characters there (PX4 writes the NUL at
index 49). So we send a text of up to 49 characters as one chunk, anything longer in 50-character chunks with
the last one shorter than 50 (an empty chunk ends a text that is a multiple of 50), and write our messages to
fit :data:`MAX_CHARS` (longer ones are cut, with "..." at the end).

It lives outside :mod:`companion.service` because the simulator imports it: importing that package costs about a
second (the planner's numerics), which, paid on the first STATUSTEXT a running simulator received, stalled it
for 12 s of vehicle time at speed-up 12.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["CHUNK_CHARS", "MAX_CHARS", "SINGLE_MAX_CHARS", "Reassembler", "chunks"]

CHUNK_CHARS = 50
SINGLE_MAX_CHARS = 49
MAX_CHARS = 126  # PX4's log_message_s text[127]
MISSING = "[ missing ... ]"


def chunks(text: str) -> list[str]:
    """The chunk texts for ``text`` (ASCII, cut to :data:`MAX_CHARS`); one chunk if it fits in 49 characters."""
    if len(text) > MAX_CHARS:
        text = text[: MAX_CHARS - 3] + "..."
    if len(text) <= SINGLE_MAX_CHARS:
        return [text]
    out = [text[i : i + CHUNK_CHARS] for i in range(0, len(text), CHUNK_CHARS)]
    if len(out[-1]) == CHUNK_CHARS:
        out.append("")  # the last chunk must hold the NUL
    return out


@dataclass(slots=True)
class Reassembler:
    """PX4's reassembly, one per sender: feed (id, chunk_seq, text) and get complete messages back."""

    _id: int = 0
    _seq: int = -1
    _text: str = ""
    _severity: int = 0
    done: list[tuple[int, str]] = field(default_factory=list)  # (severity, text)

    def feed(self, severity: int, text: str, msg_id: int, chunk_seq: int) -> list[tuple[int, str]]:
        out: list[tuple[int, str]] = []
        if self._id and msg_id != self._id:  # the last chunk of the pending one was lost
            out.append((self._severity, (self._text + MISSING)[:MAX_CHARS]))
            self._id, self._seq, self._text = 0, -1, ""
        if msg_id == 0:
            out.append((severity, text[:SINGLE_MAX_CHARS]))
        else:
            if self._id != msg_id:
                self._severity = severity
            if chunk_seq == 0:
                self._text = text
            else:
                if chunk_seq != self._seq + 1:
                    self._text = (self._text + MISSING)[:MAX_CHARS]
                self._text = (self._text + text)[:MAX_CHARS]
            self._seq = chunk_seq
            if len(self._text) >= MAX_CHARS or len(text) < CHUNK_CHARS:
                out.append((self._severity, self._text))
                self._id, self._seq, self._text = 0, -1, ""
            else:
                self._id = msg_id
        self.done += out
        return out
