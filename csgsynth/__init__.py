"""csgsynth: 3D models (meshes, OpenSCAD programs) to compact CSG trees and BSH.

The subpackages are the pipeline's stages: :mod:`csgsynth.csg` (data model),
:mod:`csgsynth.geometry` (mesh in, discrete problem out), :mod:`csgsynth.encodings`
(problem to formula), :mod:`csgsynth.synth` (the algorithms) and :mod:`csgsynth.bsh`
(boundary-sampled halfspaces).
"""

from importlib.metadata import PackageNotFoundError, version as _version

from .errors import CsgsynthError, InputError

try:
    __version__ = _version("csgsynth")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"


def synthesize(model, **options):
    """Synthesize a CSG tree for ``model`` (a path or a trimesh); see :func:`csgsynth.synth.run.synthesize`."""
    from .synth.run import synthesize as _synthesize

    return _synthesize(model, **options)


__all__ = ["__version__", "CsgsynthError", "InputError", "synthesize"]
