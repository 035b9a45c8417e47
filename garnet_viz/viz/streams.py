"""Recording streams that leave nothing behind. Rerun 0.41 keeps every recording stream
(two threads each, and its buffers) until it is released explicitly, and its
``send_blueprint`` keeps the blueprint's own stream open besides, so that a process that
makes hundreds of recordings or sends many layouts would grow without end."""

from __future__ import annotations

import rerun as rr
import rerun.blueprint as rrb
from rerun import bindings


def send_blueprint(
    rec: rr.RecordingStream,
    layout: rrb.Blueprint,
    *,
    make_active: bool = True,
    make_default: bool = True,
) -> None:
    """``rec.send_blueprint(layout, make_active=..., make_default=...)``, the same
    messages, with the blueprint's stream closed after: rerun 0.41 builds it the same way
    (``rerun.blueprint.api.create_in_memory_blueprint``) but leaves it open, its memory
    sink and the stream referring to each other, so that nothing ever releases it."""
    stream = rr.RecordingStream._from_native(
        bindings.new_blueprint(
            application_id=rec.get_application_id(),
            make_default=False,
            make_thread_default=False,
            default_enabled=True,
        )
    )
    try:
        stream.set_time("blueprint", sequence=0)
        layout._log_to_stream(stream)
        storage = stream.memory_recording().storage
        bindings.send_blueprint(storage, make_active, make_default, recording=rec.to_native())
    finally:
        stream.disconnect()


def release_closed_streams() -> None:
    """End the threads and free the buffers of every recording stream nothing refers to
    any more, as ``rr.init`` does before it starts a recording (rerun 0.41 keeps a dropped
    stream otherwise, for the life of the process). That call also flushes the streams
    still open and clears the global recording: the global one is put back; where an open
    stream cannot flush (its viewer gone), the closed ones wait for the next call."""
    kept = rr.get_global_data_recording()
    try:
        bindings.flush_and_cleanup_orphaned_recordings()
    except RuntimeError:
        pass  # rerun reports that stream's failure itself; the bytes are made
    finally:
        if kept is not None:
            rr.set_global_data_recording(kept)
