"""Session recordings: MCAP files of every run (operator input, joints, commands, selection, events)."""

from server.recording.recording_reader import Recording, RecordingError, read_recording
from server.recording.retention import RecordingLimits
from server.recording.service_recording import ServiceRecording
from server.recording.session_recorder import RecordingStatus, SessionRecorder

__all__ = [
    "Recording",
    "RecordingError",
    "RecordingLimits",
    "RecordingStatus",
    "ServiceRecording",
    "SessionRecorder",
    "read_recording",
]
