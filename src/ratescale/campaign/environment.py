"""The environment of every campaign worker, a local process (:mod:`ratescale.campaign.runner`)
or a SLURM job's worker (:mod:`ratescale.campaign.slurm`, the job script's prologue)."""

#: One thread each: the workers are the parallelism.
WORKER_ENV = {
    "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1", "VECLIB_MAXIMUM_THREADS": "1",
}
