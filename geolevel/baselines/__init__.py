"""Adapters that turn other systems' outputs into contact lines scored by geolevel's own code.

- `tcld`: TCLD prediction files (Bezier points in 512-crop pixels, keyed by mask path);
- `masks`: liquid masks (CMU-Liquid style): the top boundary of the liquid inside the container;
- `learned`: a liquid-segmentation network trained here (``baselines/learned/``), run by
  onnxruntime (the ``onnx`` extra), its masks turned into lines by `masks`.

`geolevel.evaluation.score_lines` scores any ``{(scene, im_id, gt_idx): line or None}``.
"""
