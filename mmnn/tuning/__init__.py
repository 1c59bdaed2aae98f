"""``mmnn tune``: the league's tuning procedure for any scenarios.

:func:`tune` searches each decoupler's own parameters (:mod:`.space`) on
the scenarios' tuning seed, keeps the settings within the effort bound and
stable with margin, and chooses one setting shared by every scenario by the
geometric mean of the reductions (:mod:`.select`); :class:`TuneOutcome`
holds every run and writes ``tuned.toml``, ``tuning.json`` and
``tuning.md`` (:mod:`.report`). See ``docs/tuning.md``.
"""

from .report import TuneOutcome
from .request import check_decouplers
from .run import tune
from .select import EFFORT_BOUND, MARGIN_ERROR_RATIO, Score, Selection, choose
from .space import TUNABLE, SearchSpace, search_space

__all__ = [
    "EFFORT_BOUND",
    "MARGIN_ERROR_RATIO",
    "TUNABLE",
    "Score",
    "SearchSpace",
    "Selection",
    "TuneOutcome",
    "check_decouplers",
    "choose",
    "search_space",
    "tune",
]
