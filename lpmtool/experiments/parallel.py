"""Where the accuracy sweeps and model fits run: joblib processes here, or a Dask cluster.

Only work whose result does not depend on the machine being quiet runs here (fits, accuracy); every timing is
measured afterwards, sequentially, in the main process. `--dask ADDRESS` connects a `distributed.Client` and runs
the same joblib calls on the cluster through joblib's ``dask`` backend; its workers need lpmtool installed.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any

from lpmtool.errors import BadInput
from lpmtool.experiments.progress import Advance

# loky reaps idle workers and, when a later batch reuses the executor, may warn that "a worker stopped while
# some jobs were given to the executor": the jobs are resubmitted and nothing is lost, so the line is only noise
# in eval's output (seen between the two perceptual spaces, after the sequential timing stages).
warnings.filterwarnings("ignore", message="A worker stopped while some jobs were given to the executor",
                        category=UserWarning)


class Executor:
    """Runs independent calls in parallel and yields results in order, advancing a progress bar per result.

    Parameters
    ----------
    jobs : joblib ``n_jobs`` (1 = in this process, -1 = every core).
    dask_address : scheduler address (``tcp://host:8786``); when given, calls run on that Dask cluster.
    connect_timeout : how long to wait for the scheduler before giving up with a one-line error.
    """

    def __init__(self, jobs: int = 1, dask_address: str | None = None, connect_timeout: str = "10s") -> None:
        if jobs == 0:
            raise BadInput("--jobs must not be 0 (use 1 for one process, -1 for every core)")
        self.jobs = jobs
        self.dask_address = dask_address
        self.connect_timeout = connect_timeout
        self._client: Any = None

    def __enter__(self) -> Executor:
        if self.dask_address:
            try:
                from distributed import Client
            except ImportError as exc:
                raise BadInput("--dask needs the 'distributed' package: pip install 'lpmtool[dask]'") from exc
            try:
                self._client = Client(self.dask_address, timeout=self.connect_timeout)
            except (OSError, TimeoutError) as exc:
                raise BadInput(f"cannot reach the Dask scheduler at {self.dask_address}: {exc}") from exc
        return self

    def __exit__(self, *exc: object) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None
        elif self.jobs != 1:
            # loky keeps idle workers for 300 s, each holding what its last fits grew it to (about 0.4 GB after
            # the SG fits): stopped here, so that the sequential work after the parallel stages (eval's
            # generalization benchmark, whose SG training is the main process's peak) does not sum with them
            from lpmtool.experiments.run_folder import stop_workers

            stop_workers()

    @property
    def backend(self) -> str:
        return "dask" if self._client is not None else ("sequential" if self.jobs == 1 else "loky")

    @contextlib.contextmanager
    def _config(self) -> Iterator[None]:
        import joblib

        if self._client is not None:
            with joblib.parallel_config(backend="dask"):
                yield
        else:
            yield

    def map(self, fn: Callable[..., Any], calls: Sequence[tuple[Any, ...]] | Iterable[tuple[Any, ...]],
            advance: Advance | None = None) -> list[Any]:
        """``[fn(*args) for args in calls]``, in parallel; `advance(1)` after each result."""
        calls = list(calls)
        tick = advance or (lambda n=1: None)
        if self._client is None and self.jobs == 1:
            out = []
            for args in calls:
                out.append(fn(*args))
                tick(1)
            return out
        import joblib

        with self._config():
            n_jobs = -1 if self._client is not None else self.jobs
            results = joblib.Parallel(n_jobs=n_jobs, return_as="generator")(
                joblib.delayed(fn)(*args) for args in calls)
            out = []
            for r in results:
                out.append(r)
                tick(1)
        return out
