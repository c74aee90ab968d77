"""The user's SMPL body model (not bundled: its licence), read with numpy only, fitted to the
armature's rest skeleton. No bpy here; ``bake`` turns the result into a skinned mesh.

Formats: the ``.npz`` that smplx reads (``v_template (V,3)``, ``f (F,3)``, ``weights (V,24)``,
``J_regressor (24,V)``, ``kintree_table``, ``shapedirs (V,3,B)``), and the original ``.pkl``,
unpickled without chumpy or scipy (their objects are replaced by stand-ins that keep the arrays).
"""

from __future__ import annotations

import pickle
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# Preferred first: the neutral body suits a motion of unknown gender.
MODEL_NAMES = ("SMPL_NEUTRAL", "SMPL_MALE", "SMPL_FEMALE", "basicModel_neutral_lbs_10_207_0_v1.0.0",
               "basicmodel_m_lbs_10_207_0_v1.0.0", "basicModel_f_lbs_10_207_0_v1.0.0")
REQUIRED = ("v_template", "f", "weights", "J_regressor", "kintree_table", "shapedirs")
NUM_BODY = 22  # SMPL's joints 22, 23 are the hands; the armature ends at the wrists (20, 21)
FIT_BETAS = 10
FIT_ITERATIONS = 20


class SmplModelError(ValueError):
    """A model file that cannot be used; the message is one line for an operator report."""


@dataclass
class SmplModel:
    path: Path
    v_template: np.ndarray  # (V, 3), SMPL's Y-up frame
    faces: np.ndarray  # (F, 3) int
    weights: np.ndarray  # (V, 24)
    j_regressor: np.ndarray  # (24, V) dense
    shapedirs: np.ndarray  # (V, 3, B)


def find_model_file(folder: str | Path) -> Path | None:
    """The model file in ``folder`` (also its ``smpl/`` subfolder, smplx's layout), or None."""
    folder = Path(folder)
    for base in (folder, folder / "smpl"):
        for name in MODEL_NAMES:
            for ext in (".npz", ".pkl"):
                for path in (base / f"{name}{ext}", base / f"{name.lower()}{ext}"):
                    if path.is_file():
                        return path
    return None


class _Stand_in:
    """Takes the place of a chumpy or scipy.sparse object while unpickling, keeping its state."""

    kind = ""

    def __init__(self, *args, **kwargs) -> None:
        self.state = None

    def __setstate__(self, state) -> None:
        self.state = state


class _NoChumpyUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str):
        if module.split(".")[0] in ("chumpy", "scipy"):
            return type(name, (_Stand_in,), {"kind": f"{module}.{name}"})
        return super().find_class(module, name)


def _to_array(value, key: str) -> np.ndarray:
    """A plain array from a pickled value: numpy as is, chumpy ``Ch`` by its ``x``, sparse made dense."""
    if not isinstance(value, _Stand_in):
        return np.asarray(value)
    state = value.state if isinstance(value.state, dict) else {}
    if "x" in state:  # chumpy.Ch keeps its value in x
        return np.asarray(state["x"])
    if "indptr" in state:  # scipy.sparse csc/csr matrix
        shape = tuple(state.get("_shape") or state.get("shape"))
        data, indices, indptr = (np.asarray(state[k]) for k in ("data", "indices", "indptr"))
        csc = "csc" in value.kind
        dense = np.zeros(shape if csc else shape[::-1])
        for c in range(len(indptr) - 1):
            dense[indices[indptr[c]:indptr[c + 1]], c] = data[indptr[c]:indptr[c + 1]]
        return dense if csc else dense.T
    raise SmplModelError(f"its {key} is a {value.kind} object that cannot be read without chumpy; "
                         "convert the file to .npz (smplx's tools/clean_ch.py)")


def _read_arrays(path: Path) -> dict[str, np.ndarray]:
    if path.suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as data:
                return {k: data[k] for k in data.files}
        except ValueError:  # object arrays: never unpickled from an npz
            raise SmplModelError("it holds pickled objects; save the arrays as plain numpy") from None
    with path.open("rb") as f:
        raw = _NoChumpyUnpickler(f, encoding="latin1").load()  # the original files are Python 2 pickles
    if not isinstance(raw, dict):
        raise SmplModelError("it is not a dictionary of arrays")
    return {k: _to_array(v, k) for k, v in raw.items() if k in REQUIRED}


def load_model(path: str | Path) -> SmplModel:
    """Read and check an SMPL model file; raises :class:`SmplModelError` with a one-line reason."""
    path = Path(path)
    try:
        arrays = _read_arrays(path)
    except SmplModelError as exc:
        raise SmplModelError(f"{path.name}: {exc}") from None
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError, ValueError) as exc:
        raise SmplModelError(f"{path.name}: cannot read it ({exc.__class__.__name__}: {exc})") from None
    missing = [k for k in REQUIRED if k not in arrays]
    if missing:
        raise SmplModelError(f"{path.name}: not an SMPL model, it lacks {', '.join(missing)}")
    v = np.asarray(arrays["v_template"], dtype=np.float64)
    n = len(v)
    model = SmplModel(path, v, np.asarray(arrays["f"], dtype=np.int64), np.asarray(arrays["weights"], dtype=np.float64),
                      np.asarray(arrays["J_regressor"], dtype=np.float64), np.asarray(arrays["shapedirs"], dtype=np.float64))
    shapes = {"v_template": (v.shape, (n, 3)), "weights": (model.weights.shape, (n, 24)),
              "J_regressor": (model.j_regressor.shape, (24, n)), "shapedirs": (model.shapedirs.shape[:2], (n, 3))}
    for key, (got, want) in shapes.items():
        if tuple(got) != want:
            raise SmplModelError(f"{path.name}: {key} has shape {tuple(got)}, expected {want}")
    if model.faces.ndim != 2 or model.faces.shape[1] != 3 or model.faces.min() < 0 or model.faces.max() >= n:
        raise SmplModelError(f"{path.name}: f is not a (F, 3) list of vertex indices")
    return model


def _z_up(p: np.ndarray) -> np.ndarray:
    """SMPL's Y-up frame to the armature's Z-up one: (x, y, z) -> (x, -z, y), left stays +X."""
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1)


def body_weights(model: SmplModel) -> np.ndarray:
    """``(V, 22)`` skin weights for the SMPL-22 bones: the hands' columns go into the wrists."""
    w = model.weights[:, :NUM_BODY].copy()
    w[:, 20:22] += model.weights[:, 22:24]
    return w


def fit_vertices(model: SmplModel, joints: np.ndarray) -> np.ndarray:
    """Template vertices ``(V, 3)`` in the armature's frame whose regressed joints sit on ``joints``
    ``(22, 3)`` (the armature's rest heads).

    First the body shape (betas, least squares with a little damping) fits the skeleton's
    proportions; what is left is moved through the skin weights, repeated until the regressed
    joints match (the regressor is nearly inverse to the weights, so this converges fast).
    """
    joints = np.asarray(joints, dtype=np.float64)
    v0 = _z_up(model.v_template)
    dirs = _z_up(np.moveaxis(model.shapedirs[:, :, :FIT_BETAS], 1, 2))  # (V, B, 3)
    jr = model.j_regressor[:NUM_BODY]
    j0 = jr @ v0
    # Joint positions are linear in the betas: J(b) = j0 + A b, aligned at the pelvis.
    a = np.einsum("jv,vbc->jcb", jr, dirs)
    a = (a - a[:1]).reshape(-1, dirs.shape[1])
    target = ((joints - joints[0]) - (j0 - j0[0])).reshape(-1)
    betas = np.linalg.solve(a.T @ a + 1e-3 * np.eye(a.shape[1]), a.T @ target)
    verts = v0 + np.einsum("vbc,b->vc", dirs, betas)
    weights = body_weights(model)
    worst = np.inf
    for _ in range(FIT_ITERATIONS):
        residual = joints - jr @ verts
        err = np.abs(residual).max()
        if err < 1e-5 or err >= worst:  # done, or (an odd regressor) no longer improving
            break
        worst = err
        verts = verts + weights @ residual
    return verts
