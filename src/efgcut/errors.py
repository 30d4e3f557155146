"""Errors that efgcut raises for bad input or failed numerics.

Every error carries a message meant for the user: it names the setting at fault and the fix.
The CLI prints the message and exits non-zero without a traceback.
"""

from __future__ import annotations


class EfgcutError(Exception):
    """Base class of every error efgcut raises on purpose."""


class SettingError(EfgcutError, ValueError):
    """A setting has an invalid value. The message names the setting and the valid range."""

    def __init__(self, setting: str, problem: str, fix: str, option: str | None = None):
        self.setting, self.option = setting, option
        named = f"setting '{setting}' (--{option})" if option else f"setting '{setting}'"
        super().__init__(f"{named}: {problem}. Fix: {fix}.")


#: The largest d_max worth suggesting (the upper end of the setting's range in CuttingCase).
D_MAX_USEFUL = 5.0


class SingularMomentMatrixError(EfgcutError, ArithmeticError):
    """The MLS moment matrix A(x) is singular or badly conditioned at some point.

    growth_factor is how much the supports must grow for the point to be covered well; when the
    caller knows d_max it re-raises with `with_d_max` so that the message names the d_max to use.
    """

    def __init__(
        self,
        detail: str,
        point: tuple[float, float],
        n_covering: int,
        growth_factor: float,
        d_max: float | None = None,
    ):
        self.detail, self.point, self.n_covering = detail, point, n_covering
        self.growth_factor, self.d_max = growth_factor, d_max
        if d_max is None:
            fix = (
                f"enlarge the supports by a factor of at least {growth_factor:.3g} "
                "(raise d_max accordingly) or add nodes near that point"
            )
        elif not growth_factor * d_max <= D_MAX_USEFUL:
            # a factor of 1e300 is no advice: no support size covers such a point well
            fix = (
                f"add nodes near that point, or check the fine-zone settings: no d_max up to {D_MAX_USEFUL:g} "
                f"(now {d_max:g}) covers it"
            )
        else:
            fix = f"set d_max to at least {d_max * growth_factor:.3g} (now {d_max:g}) or add nodes near that point"
        super().__init__(f"{detail}. Fix: {fix}.")

    def with_d_max(self, d_max: float) -> SingularMomentMatrixError:
        return SingularMomentMatrixError(self.detail, self.point, self.n_covering, self.growth_factor, d_max)


class SolverError(EfgcutError, ArithmeticError):
    """A linear or nonlinear solve failed."""


class ConvergenceError(EfgcutError):
    """The incremental solution could not be continued: names the advance, what failed and the
    setting to change."""


# --- input, resource and run-folder errors ---------------------------------------------------


class ResourceError(SettingError):
    """A case would need more memory or time than its limit: refused before anything is built."""


class FolderError(EfgcutError):
    """An output folder cannot be used (a file, unwritable, holds something else, in use)."""


class OutputError(FolderError):
    """A run's results could not be written (a full disk, a lost mount, a revoked permission): a
    property of where it writes, not of its case, so a sweep stops (resumably) instead of recording
    the case as failed. path is the file or folder that could not be written."""

    def __init__(self, message: str, path: str | None = None, errno: int | None = None):
        self.path, self.errno = path, errno
        super().__init__(message)


class Interrupted(BaseException):
    """Ctrl-C (SIGINT), SIGTERM or SIGHUP in the CLI. Not a KeyboardInterrupt, which click would
    swallow into a bare exit without saying what was kept; a BaseException, so that no `except
    Exception` records it as a failed case. signum is the signal that stopped the command."""

    def __init__(self, signum: int = 2):
        self.signum = signum
        super().__init__(signum)
