"""prix from Python: NAVSIM scoring (PDMS / EPDMS), scene sources, closed-loop driving and the
PRIX planner, with the C++ doing the work and NumPy arrays at the border (docs/python.md).

    import prix
    src = prix.Source("navsim:/data/openscene,split=test,filter=navtest.yaml")
    scene = src.scene(src.tokens("navtest")[0], images=False)
    prix.Scorer("pdms").score(scene, trajectory)        # {'NC': 1.0, 'DAC': 1.0, ..., 'PDMS': 0.93, ...}

Every error is a prix.Error carrying the line the prix CLI prints. `import prix` does not load
LibTorch; prix.Planner (and the first `checkpoint:W` agent) does, once (~1.5 s).
"""
from ._prix import (  # noqa: F401
    Camera,
    Error,
    Scene,
    Scorer,
    Source,
    drive,
    evaluate,
    read_cases,
    stitch,
    submission_pickle,
    write_submission,
)
from . import _prix

__all__ = [
    "Camera", "Error", "Planner", "Scene", "Scorer", "Source", "drive", "evaluate", "read_cases", "stitch",
    "submission_pickle", "write_submission",
]


class Planner:
    """A trained prix checkpoint (PRIX, its presets, the ego-status MLP) ready to plan.

    Planner(checkpoint, threads=0, denoising_steps=2, noise="zero", seed=0, precision="fp32")

    plan(images, status) -> {"trajectory": [8, 3], "modes": [K, 8, 3], "scores": [K]} (float32,
    ego frame at t = 0) where images is
      * [cam_l0, cam_f0, cam_r0]: three HxWx3 uint8 RGB views (16:9; cropped, stitched and resized
        exactly as `prix plan --images` and the training builders do),
      * the stitched uint8 image [image_height, image_width, 3], or
      * the model's camera input: float32 [3, H, W] (RGB in [0, 1]) or [B, 3, H, W];
    and status is the 8-value status [8] (command one-hot left/straight/right/unknown, vx, vy, ax,
    ay) or a batch [B, 8] (outputs then gain the batch axis).
    plan_scene(scene) plans a prix.Scene loaded with images, as `prix plan --data ... --scene` does.
    """

    def __init__(self, checkpoint, threads=0, denoising_steps=2, noise="zero", seed=0, precision="fp32"):
        from . import _planner  # LibTorch: loaded here, not at `import prix`

        self._p = _planner.Planner(str(checkpoint), threads, denoising_steps, noise, seed, precision)
        self.checkpoint = str(checkpoint)

    @property
    def model(self):
        return self._p.model

    @property
    def image_size(self):
        """(width, height) of the model's stitched camera input."""
        return self._p.image_width, self._p.image_height

    def camera_input(self, images):
        """The model's camera input [3, H, W] float32 from three views or a stitched uint8 image."""
        import numpy as np

        w, h = self.image_size
        if isinstance(images, (list, tuple)):
            return _prix._images_feature(images, w, h, self._p.three_camera_stitch_only)
        if isinstance(images, np.ndarray) and images.dtype == np.uint8:
            if images.ndim != 3 or images.shape != (h, w, 3):
                raise Error(f"images: a stitched uint8 image must be [{h}, {w}, 3] for this model, got {list(images.shape)}")
            return np.ascontiguousarray(images.transpose(2, 0, 1), dtype=np.float32) / np.float32(255.0)
        return images  # the camera tensor itself; _planner checks dtype and shape

    def plan(self, images, status):
        return self._p.plan(self.camera_input(images), status)

    def plan_scene(self, scene):
        if not isinstance(scene, Scene):
            raise Error("plan_scene: expected a prix.Scene")
        w, h = self.image_size
        return self._p.plan(scene.camera_feature(w, h, self._p.three_camera_stitch_only), scene.status)

    def __repr__(self):
        return f"<prix.Planner {self.model} {self.checkpoint}>"
