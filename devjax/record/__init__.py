"""Rerun recordings of a run: what each stage did, to scrub through in the rerun viewer.

A recording is made from a complete stage's artifacts (and a replay of a bounded sample
of its executions) after the stage, never inside it: recording off costs nothing. Its
settings are ``RecordConfig`` (stages/config.py), the ``record`` section of a run's config.

  stream.py   one stage's recording stream, the timelines, the merge into recording.rrd
  shapes.py   a MuJoCo world as rerun 3-D shapes
  camera.py   range images and their segmentation
  stage1.py, stage2.py, stage3.py   what each stage logs
  viewer.py   ``devjax view``: the native or web viewer on a run's recording
"""
