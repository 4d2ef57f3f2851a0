"""The web viewer: live and replayed manipulation in the browser, and the operator console (viser).

``dexskill view RECORDING.h5`` replays (:func:`open_replay`); ``--view`` on
``dexskill rotate`` and ``dexskill sim grasp`` shows a run live
(:class:`LiveView`), with :class:`OperatorConsole` driving it. Pages bind
loopback unless told otherwise (:class:`BindAddress`). docs/viewer.md is the guide.
"""

from dexskill.viewer.address import BindAddress, is_loopback
from dexskill.viewer.console import OperatorConsole
from dexskill.viewer.live import LiveView
from dexskill.viewer.plots import PlotSpec
from dexskill.viewer.recording_stream import RecordingStream
from dexskill.viewer.replay import ReplayViewer, open_replay
from dexskill.viewer.server import ViewerServer
from dexskill.viewer.skill_browser import SkillBrowser
from dexskill.viewer.snapshot import Kinematics, Snapshot

__all__ = [
    "BindAddress",
    "Kinematics",
    "LiveView",
    "OperatorConsole",
    "PlotSpec",
    "RecordingStream",
    "ReplayViewer",
    "SkillBrowser",
    "Snapshot",
    "ViewerServer",
    "is_loopback",
    "open_replay",
]
