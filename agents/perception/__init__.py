"""Perception: the block's pose read off gym-pusht-style frames, by colour (``pose_reader``)
or by learned keypoints (``keypoint_reader``), ahead of a stored state policy."""
