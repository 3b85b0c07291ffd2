"""Runs an `aro export` TorchScript policy the way a user would.

usage: torchscript_policy.py POLICY.pt OBS.txt OUT.json
OBS.txt holds one observation per line (whitespace-separated numbers).
OUT.json gets the actions of the whole batch (float64 and float32 input),
of each observation alone, the output dtypes and the embedded metadata.
"""
import json
import sys

import torch


def main(policy_path, obs_path, out_path):
    extra = {"aro_policy.json": ""}
    policy = torch.jit.load(policy_path, _extra_files=extra)
    with open(obs_path) as f:
        rows = [[float(x) for x in line.split()] for line in f if line.strip()]
    obs = torch.tensor(rows, dtype=torch.float64)
    batch = policy(obs)
    single = [policy(o).tolist() for o in obs]
    batch32 = policy(obs.float())
    try:
        policy(obs[:, :-1])
        wrong_size = "accepted"
    except Exception as e:  # a torch.jit error carrying our message
        wrong_size = str(e)
    json.dump({"batch": batch.tolist(), "single": single, "batch32": batch32.tolist(),
               "dtype": str(batch.dtype), "dtype32": str(batch32.dtype),
               "shape": list(batch.shape), "single_shape": list(policy(obs[0]).shape),
               "wrong_size": wrong_size, "metadata": json.loads(extra["aro_policy.json"])},
              open(out_path, "w"))


if __name__ == "__main__":
    main(*sys.argv[1:4])
