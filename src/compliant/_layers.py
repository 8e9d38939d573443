"""The layer order of the package: the one list `tests/test_layering.py` and docs/architecture.md hold to.

Each room is a tuple of module prefixes; a module belongs to the room of its
longest matching prefix (`compliant` names the package's `__init__` only, no
prefix: a module no room names has none, and the layering test says so). A module may import from its own room and from the
rooms before it, never from one after it (at module level or inside a
function), and no two files may import each other through any chain.
`ALIASES` is the top room: re-export modules kept so that old import paths
still work; nothing inside the package imports them.
"""

LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("base", ("compliant", "compliant.errors", "compliant._check", "compliant.config", "compliant._layers",
              "compliant._native", "compliant._plant")),
    ("spatial", ("compliant.spatial",)),
    ("model", ("compliant.model",)),
    ("sensors", ("compliant.sensors",)),
    ("trajectory", ("compliant.trajectory",)),
    ("control", ("compliant.control",)),
    ("plant", ("compliant.plant",)),
    ("drivers", ("compliant.drivers",)),
    ("sim", ("compliant.sim",)),
    ("runtime", ("compliant.runtime",)),
    ("analysis", ("compliant.analysis",)),
    ("tasks", ("compliant.tasks",)),
    ("viewer", ("compliant.viewer",)),
    ("studies", ("compliant.studies",)),
    ("bench", ("compliant.bench",)),
    ("app", ("compliant.app",)),
    ("aliases", ("compliant.robots", "compliant.dynamics", "compliant.kinematics", "compliant.cli")),
)

# Third-party modules a function may import lazily (optional, platform-only or heavy), each
# such import marked `# noqa: PLC0415 (<why>)` on its line.
LAZY_OK: frozenset[str] = frozenset({"resource", "tracemalloc", "pinocchio", "matplotlib", "mujoco", "scipy",
                                "optuna", "ray", "imageio_ffmpeg", "OpenGL", "PIL", "rerun"})
