"""The run video: a 1280 x 720 MP4 at 30 frames per simulated second, rendered beside the simulation.

:class:`VideoRecorder` is what a run uses; the rest are its parts: the messages it hands the
renderer process (:mod:`.messages`), the renderer (:mod:`.renderer`), the scene around the robot
(:mod:`.scene`), the robot's drawing (:mod:`.robot_drawing`), the text and camera inset
(:mod:`.overlay`) and the MP4 encoder (:mod:`.encoder`).
"""

from megapick.sim.video.messages import CameraView, Caption, InsetBox, VideoStatus, VideoSummary
from megapick.sim.video.recorder import VideoRecorder

__all__ = ["Caption", "CameraView", "InsetBox", "VideoRecorder", "VideoStatus", "VideoSummary"]
