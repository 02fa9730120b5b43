"""The standard 2D laser datasets, built in: a registry of the corrected CARMEN logs and where their files are.

Each is one of the Radish logs whose FLASER poses were SLAM-corrected (the reference data of Kümmerle et al.,
"On measuring the accuracy of SLAM algorithms", 2009), as redistributed in the public repository acschaefer/ple
(folder data/carmen), pinned to one commit: the registry knows each file's URL at that commit, its sha256, its
size and its FLASER line count. A file is found
1. in $SLAMBENCH_DATA, a folder holding the files as distributed (`intel-corrected.log.gz`, ...), looked in
   first (offline machines, clusters without internet);
2. else in the platform cache folder (pooch.os_cache("slambench")/datasets), downloaded there by pooch with a
   progress bar on first use (`slambench data fetch NAME|all` does it ahead of time).
Either way the file must have the registered sha256: every user runs the same bytes. A registered dataset is a
built-in map (maps.logs registers one source per dataset), read like any `log:`.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

from slambench.errors import InputError
from slambench.store.cache import MemoryCache

DATA_ENV = "SLAMBENCH_DATA"
REPOSITORY = "acschaefer/ple"
COMMIT = "cfcb5a7f12a793b616357381a688cfcc26eed347"
BASE_URL = f"https://raw.githubusercontent.com/{REPOSITORY}/{COMMIT}/data/carmen/"
SUFFIX = "-corrected.log.gz"
_HASHES: MemoryCache[str] = MemoryCache(32, "dataset file hashes")


@dataclass(frozen=True)
class Dataset:
    name: str
    building: str
    sha256: str
    size: int  # bytes of the file as distributed (gzip-compressed)
    flaser: int  # FLASER lines: the scans of the log

    @property
    def filename(self) -> str:
        return self.name + SUFFIX

    @property
    def url(self) -> str:
        return BASE_URL + self.filename


# Sizes and FLASER counts were measured on the files themselves (`zcat FILE | grep -c ^FLASER`).
DATASETS: dict[str, Dataset] = {
    d.name: d
    for d in (
        Dataset(
            "acapulco",
            "Acapulco Convention Center",
            "fbd19a018534dee751606a9520fd6be25c86f3d7f1f7d849b1834d047b330116",
            435137,
            861,
        ),
        Dataset(
            "aces",
            "University of Texas at Austin, ACES building",
            "5434d44384166250608a64d3a8c32de84512f82c46cb60a2657f138592024569",
            202430,
            440,
        ),
        Dataset(
            "csail",
            "MIT CSAIL building",
            "a98de24fc319651f231f9a8625b78bf1972312b86f7b00d2ddc979c4ac92ae2d",
            215275,
            406,
        ),
        Dataset(
            "fhw",
            "FHW museum",
            "4233abbfbc15baaddc730aceb3482dc660b25c9d5757005fff97a3fe083595b8",
            248123,
            488,
        ),
        Dataset(
            "freiburg-079",
            "University of Freiburg, building 079",
            "0631d30baf4b9d1d209af47da9096e876e1b4cb3d5a2d68ef9c39c5a2360a466",
            2043193,
            4791,
        ),
        Dataset(
            "freiburg-101",
            "University of Freiburg, building 101",
            "7792de88bcb050f8edba92914aea75e8ec2fb73b483c01903bd2753aa655e982",
            223460,
            292,
        ),
        Dataset(
            "freiburg-campus",
            "Freiburg campus (outdoor)",
            "534fae978c3a28fd9994c9b3327a36a2752df8339e232b9b70f96f67f76341b0",
            1318057,
            2008,
        ),
        Dataset(
            "infinite-corridor",
            "MIT Infinite Corridor",
            "6a63c51eb97aa4e720fe207e91f926c283f77b4c534903983f9c5a6cbed6ebc4",
            600141,
            1941,
        ),
        Dataset(
            "intel",
            "Intel Research Lab, Seattle",
            "71bef16e9926506cf7417995ef35ace09dbd5de067fd042a3aab85188b5480dc",
            448366,
            910,
        ),
    )
}


def dataset(name: str) -> Dataset:
    """The registered dataset `name`, or an InputError listing the known ones."""
    try:
        return DATASETS[name]
    except KeyError:
        raise InputError(f"unknown dataset {name!r}; registered: {', '.join(DATASETS)}") from None


def data_folder() -> Path | None:
    """$SLAMBENCH_DATA, the folder of files as distributed, when set."""
    value = os.environ.get(DATA_ENV)
    return Path(value).expanduser() if value else None


def download_folder() -> Path:
    """Where pooch keeps the downloaded files: the platform's cache folder for slambench."""
    import pooch

    return Path(pooch.os_cache("slambench")) / "datasets"


def local_path(name: str) -> Path | None:
    """The dataset's file when it is on this machine (SLAMBENCH_DATA first, then the download cache), else None.

    A file of the right name but another sha256 is refused: it is not the data the registry names.
    """
    entry = dataset(name)
    folder = data_folder()
    candidates = ([folder / entry.filename] if folder is not None else []) + [download_folder() / entry.filename]
    for path in candidates:
        if path.is_file():
            _check_hash(entry, path)
            return path
    return None


def path(name: str, *, progress: bool = True) -> Path:
    """The dataset's file: local when it is, else downloaded (pooch, checked against its sha256)."""
    found = local_path(name)
    return found if found is not None else fetch(name, progress=progress)


def fetch(name: str, *, progress: bool = True) -> Path:
    """Download the dataset into the download folder (nothing to do when it is there with the right hash)."""
    import pooch

    entry = dataset(name)
    pooch.get_logger().setLevel("WARNING")  # the progress bar says it is downloading; failures are one line
    try:
        fetched = pooch.retrieve(
            entry.url,
            known_hash=f"sha256:{entry.sha256}",
            fname=entry.filename,
            path=download_folder(),
            progressbar=progress,
        )
    except Exception as error:  # noqa: BLE001 - network, HTTP and hash errors all mean "not downloadable here"
        reason = "its sha256 is not the registered one" if isinstance(error, ValueError) else type(error).__name__
        raise InputError(
            f"dataset {name!r} is not local and cannot be downloaded from {entry.url} ({reason}); "
            f"put {entry.filename} in a folder and name it with {DATA_ENV}=DIR",
            key=f"maps.{name}",
        ) from None
    return Path(fetched)


def _check_hash(entry: Dataset, path: Path) -> None:
    status = path.stat()
    # Once per process while the file is unchanged: every instance of a suite resolves its dataset.
    actual = _HASHES.get_or_build((str(path), status.st_mtime_ns, status.st_size), lambda: _sha256(path))
    if actual != entry.sha256:
        raise InputError(
            f"sha256 {actual[:12]}... is not the registered {entry.sha256[:12]}... of dataset {entry.name!r}: "
            "not the file as distributed",
            source=path,
        )


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
