"""`--dask`: the sweeps run on a Dask cluster through joblib's dask backend (here a LocalCluster on loopback)."""

from __future__ import annotations

import pytest
from experiments_support import FakeLPMFactory, FakeToolkit

from lpmtool.errors import BadInput
from lpmtool.experiments import exp1_lpm_accuracy as exp1
from lpmtool.experiments.parallel import Executor

distributed = pytest.importorskip("distributed")


def test_sweep_on_a_local_dask_cluster_matches_sequential():
    inst = FakeToolkit((4, 5)).instructions()
    expected = exp1.run_fraction_sweep(inst, FakeLPMFactory(), fractions=(0.3, 0.7), trials=2, seed=5)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp://", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        with Executor(jobs=1, dask_address=cluster.scheduler_address) as ex:
            assert ex.backend == "dask"
            got = exp1.run_fraction_sweep(inst, FakeLPMFactory(), fractions=(0.3, 0.7), trials=2, seed=5,
                                          executor=ex)
            loo = exp1.run_leave_one_out(inst, FakeLPMFactory(), executor=ex)
    assert [vars(t) for t in got] == [vars(t) for t in expected]
    assert [r.instruction for r in loo] == [i.id for i in inst]


def test_unreachable_scheduler_is_bad_input():
    with pytest.raises(BadInput, match="Dask scheduler"):
        with Executor(dask_address="tcp://127.0.0.1:1", connect_timeout="1s"):
            pass
