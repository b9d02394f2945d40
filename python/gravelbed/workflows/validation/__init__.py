"""The engine against the paper's experiments: the published data (:mod:`.references`), one module per
case (:mod:`.mcgeary`, :mod:`.navaratnam`, :mod:`.gibson`) and the report (:mod:`.report`)."""

from . import gibson, mcgeary, navaratnam, references, report
from .gibson import *  # noqa: F403
from .mcgeary import *  # noqa: F403
from .navaratnam import *  # noqa: F403
from .references import *  # noqa: F403
from .report import *  # noqa: F403

__all__ = list(
    dict.fromkeys(
        [*report.__all__, *mcgeary.__all__, *references.__all__, *navaratnam.__all__, *gibson.__all__]
    )
)
