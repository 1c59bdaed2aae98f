"""The arm's visual geometry, as plain numbers for viewers.

Viewers (meshcat, anything else) must not call Pinocchio; this module reads
the URDF's ``<visual>`` elements with Pinocchio once and hands out shapes and
world transforms as numpy data.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .._validation import as_vector
from ..errors import ModelLoadError
from .macro_mini import MacroMiniModel

#: Shape kinds a :class:`VisualShape` can have.
SHAPE_KINDS = ("box", "cylinder", "sphere", "mesh")


@dataclass(frozen=True)
class VisualShape:
    """One ``<visual>`` of the URDF.

    Attributes:
        name: the geometry object's name (``<link>_<index>``).
        kind: one of :data:`SHAPE_KINDS`.
        size: box: side lengths (x, y, z) [m]; cylinder: (radius, length) [m],
            axis along the local z (URDF convention); sphere: (radius,) [m];
            mesh: scale factors (x, y, z) [1].
        mesh_path: absolute path of the mesh file (``kind == "mesh"``).
        rgba: colour from the URDF material, each in [0, 1].
        mesh_material: True when the mesh file's own materials should be
            used (the URDF gave no material that overrides them).
        parent_joint: name of the joint that carries it (``"universe"``
            for the fixed base).
        placement: pose in the parent joint's frame, (4, 4).
    """

    name: str
    kind: str
    size: tuple[float, ...]
    mesh_path: Path | None
    rgba: tuple[float, float, float, float]
    mesh_material: bool
    parent_joint: str
    placement: np.ndarray

    @property
    def fixed(self) -> bool:
        """True when it never moves (carried by the fixed base)."""
        return self.parent_joint == "universe"


class VisualGeometry:
    """The visuals of a :class:`MacroMiniModel` and their world poses.

    Args:
        model: the arm; its ``urdf_path`` is read for the ``<visual>``
            elements (mesh paths must be absolute or resolvable from the
            URDF's directory, as :func:`mmnn.assemble` writes them).

    Raises:
        ModelLoadError: the model has no URDF, or Pinocchio cannot read its
            visuals, or a visual's type is not a box, cylinder, sphere or
            mesh file.

    Attributes:
        shapes: one :class:`VisualShape` per visual, in URDF order.
    """

    def __init__(self, model: MacroMiniModel):
        if model.urdf_path is None:
            raise ModelLoadError(
                repr(model), "it was not built from a URDF; no visuals to show"
            )
        # The model layer's own Pinocchio model: the visuals must be attached
        # to the same (possibly joint-locked) kinematic tree the simulation ran.
        self._model = model.pinocchio_model
        self._nq = model.nq
        path = Path(model.urdf_path)
        package_dirs = [str(p) for p in (path.parent, *path.parents[:3])]
        try:
            geom_model = pin.buildGeomFromUrdf(
                self._model, str(path), pin.VISUAL, package_dirs=package_dirs
            )
        except (RuntimeError, ValueError) as err:
            raise ModelLoadError(
                path, f"Pinocchio could not read its visuals ({err})"
            ) from err
        self._geom_model = geom_model
        self._geom_data = geom_model.createData()
        self._data = self._model.createData()
        names = list(self._model.names)
        self.shapes = tuple(
            _shape(obj, names[obj.parentJoint], path)
            for obj in geom_model.geometryObjects
        )

    def __len__(self) -> int:
        return len(self.shapes)

    def transforms(self, q) -> np.ndarray:
        """World pose of every visual at ``q``, (n_shapes, 4, 4).

        Args:
            q: joint positions, (nq,) [rad].
        """
        q = as_vector(q, self._nq, "q")
        pin.forwardKinematics(self._model, self._data, q)
        pin.updateGeometryPlacements(
            self._model, self._data, self._geom_model, self._geom_data
        )
        return np.array([placement.homogeneous for placement in self._geom_data.oMg])

    def transforms_along(self, qs: np.ndarray) -> np.ndarray:
        """:meth:`transforms` for each row of ``qs``, (n_q, n_shapes, 4, 4)."""
        return np.array([self.transforms(q) for q in np.atleast_2d(qs)])


def _shape(obj, parent_joint: str, urdf: Path) -> VisualShape:
    geometry = obj.geometry
    kind = type(geometry).__name__
    mesh_path = None
    if kind == "Box":
        size = tuple(float(x) for x in 2.0 * np.asarray(geometry.halfSide))
        kind = "box"
    elif kind == "Cylinder":
        size = (float(geometry.radius), 2.0 * float(geometry.halfLength))
        kind = "cylinder"
    elif kind == "Sphere":
        size = (float(geometry.radius),)
        kind = "sphere"
    elif obj.meshPath and Path(obj.meshPath).suffix.lower() in (".dae", ".stl", ".obj"):
        mesh_path = Path(obj.meshPath)
        if not mesh_path.is_absolute():
            mesh_path = (urdf.parent / mesh_path).resolve()
        if not mesh_path.is_file():
            raise ModelLoadError(
                urdf, f"visual {obj.name!r}: its mesh file {mesh_path} does not exist"
            )
        size = tuple(float(x) for x in obj.meshScale)
        kind = "mesh"
    else:
        raise ModelLoadError(
            urdf,
            f"visual {obj.name!r} is a {kind} ({obj.meshPath or 'no file'}); "
            "only box, cylinder, sphere and .dae/.stl/.obj meshes can be shown",
        )
    return VisualShape(
        name=obj.name,
        kind=kind,
        size=size,
        mesh_path=mesh_path,
        rgba=tuple(float(x) for x in obj.meshColor),
        mesh_material=kind == "mesh" and not obj.overrideMaterial,
        parent_joint=parent_joint,
        placement=obj.placement.homogeneous.copy(),
    )
