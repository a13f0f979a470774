"""Compares two drilltwin output roots dataset by dataset (the Dask check, check_dask.sh).

    python tests/dask/compare.py SINGLE MERGED

Every dataset of SINGLE (a directory with _manifest.json) must be in MERGED with the same content
hash, the same files (paths and SHA-256) and the same provenance (config hash and inputs), and its
table, read with pyarrow (hive partitions), must be equal row for row. Exit 1 on any difference.
"""

import json
import sys
from pathlib import Path

import pyarrow.dataset as ds


def manifests(root: Path) -> dict:
    return {
        p.parent.name: json.loads(p.read_text())
        for p in sorted(root.glob("*/_manifest.json"))
        if not p.parent.name.startswith((".", "_"))
    }


def table(root: Path, m: dict):
    files = [str(root / m["dataset"] / f["path"]) for f in m["files"]]
    if not files:
        return None
    part = ds.partitioning(flavor="hive") if m["partition_keys"] else None
    return ds.dataset(files, format="parquet", partitioning=part,
                      partition_base_dir=str(root / m["dataset"])).to_table()


def main(single: Path, merged: Path) -> int:
    a, b = manifests(single), manifests(merged)
    if not a:
        print(f"compare: no datasets in {single}")
        return 1
    problems = []
    for name, ma in a.items():
        mb = b.get(name)
        if mb is None:
            problems.append(f"{name}: missing from {merged}")
            continue
        for key in ("content_hash", "config_hash", "inputs", "files", "partitions", "rows", "columns"):
            if ma[key] != mb[key]:
                problems.append(f"{name}: {key} differs")
        if "shard" in mb:
            problems.append(f"{name}: merged manifest still names a shard")
        ta, tb = table(single, ma), table(merged, mb)
        if (ta is None) != (tb is None) or (ta is not None and not ta.equals(tb)):
            problems.append(f"{name}: tables differ")
    for p in problems:
        print(f"compare: {p}")
    print(f"compare: {len(a)} datasets, {len(problems)} differences ({single} vs {merged})")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]), Path(sys.argv[2])))
