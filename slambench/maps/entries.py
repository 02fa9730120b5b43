"""Typed map entries: a grid's `maps:` item (or load_problem's entry) parsed once into one model per source kind.

The kind is told by the entry's keys, in this order: a ROS bag (`bag:`), a file map (`map:`; a ROS map when it
is a map_server YAML), a CARMEN log (`log:`), else the built-in source its name registers: the artificial scene,
`real`, a registered dataset or any other registered source. Each model keeps the entry's dict exactly as given
(`entry`: what run ids hash) and knows its path keys, whether its scans are a log's, its truth mode, its source
version and how it loads; a bad entry is refused here with one line naming its key. Nothing else in slambench
looks at an entry's keys to tell what it is.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Discriminator, PrivateAttr, Tag, TypeAdapter

from slambench.errors import InputError
from slambench.maps.base import _SOURCES, COMMON_OPTIONS, MapData
from slambench.maps.priors import prior_mode, prior_seed
from slambench.maps.sequences import SEQUENCE_KEYS, check_sequence_keys

SUITE_KEYS = ("queries", "query_seed", "query_skip")
TRUTH_MODES = ("log", "checked")
ROS_MAP_SUFFIXES = (".yaml", ".yml")


def _load_builtin_sources() -> None:
    # Imported on first use so that `slambench --help` does not pay for the scene generator.
    from slambench.maps import killian, logs, scene  # noqa: F401


class _Entry(BaseModel):
    """What every kind shares: the name, the common options and the suite keys (checked on parse)."""

    model_config = ConfigDict(extra="allow", frozen=True)
    kind: ClassVar[str]
    path_keys: ClassVar[tuple[str, ...]] = ()  # the keys whose values are paths (made absolute, hashed for ids)
    is_log: ClassVar[bool] = False  # whether its instances are drawn from a log's scans (real, datasets, logs, bags)

    name: str
    box: Any = None  # {x: [lo, hi], y: [lo, hi], alpha: [lo, hi]}: checked when applied (parse_box)
    local_box: Any = None
    start: Any = None  # [x, y, alpha]
    queries: int | None = None
    query_seed: int | None = None
    _entry: dict[str, Any] = PrivateAttr(default_factory=dict)

    @classmethod
    def _check(cls, entry: dict[str, Any]) -> None:
        if any(key in entry for key in SEQUENCE_KEYS):
            cls._check_sequence(entry)
            return
        if any(key in entry for key in SUITE_KEYS):
            suite_size(entry)
            cls._check_suite(entry)
        if "scans" in entry:
            raise InputError("'scans:' belongs to a file map (beside 'map:')", key=f"maps.{entry['name']}.scans")

    @classmethod
    def _check_suite(cls, entry: dict[str, Any]) -> None:
        raise InputError(
            "'queries:' makes a suite of a built-in map (real, artificial, a registered dataset) or of a 'log:' entry; "
            "a file map takes 'scans: [file, ...]'",
            key=f"maps.{entry['name']}.queries",
        )

    @classmethod
    def _check_sequence(cls, entry: dict[str, Any]) -> None:
        raise InputError(
            "'sequences:' makes windows of a log's scans: give it to real, a registered dataset, a 'log:' or a 'bag:'",
            key=f"maps.{entry['name']}.sequences",
        )

    @property
    def is_sequence(self) -> bool:
        """Whether the entry is a sequence suite (`sequences:`) or one window of one (`sequence:`)."""
        return any(key in self._entry for key in ("sequences", "sequence"))

    @property
    def entry(self) -> dict[str, Any]:
        """The entry's dict as given (a copy): what grid files store and run ids hash."""
        return dict(self._entry)

    @property
    def is_suite(self) -> bool:
        return any(key in self._entry for key in (*SUITE_KEYS, "scans", "sequences"))

    @property
    def truth_mode(self) -> str | None:
        """`log` or `checked` for a log's entry; None for any other (a file map's `truth:` is its given truth)."""
        return None

    @property
    def source_version(self) -> str | None:
        """The version of the built-in source the entry's name registers, part of the run ids of every entry
        without a given map (a new generator gives new ids, as an edited file does); None for an unregistered name."""
        _load_builtin_sources()
        source = _SOURCES.get(self.name)
        return None if source is None else source.version

    @property
    def instance_id(self) -> str:
        """The id of the entry when it is one instance."""
        return self.name

    @property
    def suite_count(self) -> int:
        """The number of instances a suite asks for (`queries`, or a file map's scan files)."""
        return self.queries or 0

    def source_options(self) -> dict[str, Any]:
        """The options the source reads: the entry less the common options (and less a log's truth mode)."""
        return {k: v for k, v in self.loadable().entry.items() if k not in COMMON_OPTIONS}

    def loadable(self) -> MapEntry:
        """The entry as its source and its instances read it: a log's `truth:` is the engine's, not the map's."""
        return self

    def with_entry(self, entry: Mapping[str, Any]) -> MapEntry:
        """An entry derived from this one (an instance, its paths made absolute), parsed as its own."""
        return parse_entry(entry)

    def with_absolute_paths(self, base_dir: Path) -> MapEntry:
        """The entry with each path made absolute against `base_dir` (a grid's entries, so that runs find them)."""
        entry = dict(self._entry)
        changed = False
        for key in self.path_keys:
            if isinstance(entry.get(key), str):
                entry[key] = _absolute(entry[key], base_dir)
                changed = True
        return self.with_entry(entry) if changed else self

    def build(self, base_dir: Path) -> MapData:
        """The source's MapData (the common options not yet applied: maps.load_map does)."""
        _load_builtin_sources()
        return _SOURCES[self.name].build(self.source_options(), base_dir)


def suite_size(entry: Mapping[str, Any]) -> tuple[int, int, int]:
    """(queries, query_seed, query_skip) of a suite entry, checked: `query_skip: K` leaves out the first K instances
    the rule draws, so that {queries: N, query_skip: K} is disjoint from {queries: K} (a training split)."""
    name = str(entry["name"])
    queries, seed, skip = entry.get("queries"), entry.get("query_seed", 0), entry.get("query_skip", 0)
    if isinstance(queries, bool) or not isinstance(queries, int) or queries < 1:
        raise InputError(f"'queries' must be a positive integer, not {queries!r}", key=f"maps.{name}.queries")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"'query_seed' must be a non-negative integer, not {seed!r}", key=f"maps.{name}.query_seed")
    if isinstance(skip, bool) or not isinstance(skip, int) or skip < 0:
        raise InputError(f"'query_skip' must be a non-negative integer, not {skip!r}", key=f"maps.{name}.query_skip")
    return queries, seed, skip


def _absolute(value: str, base_dir: Path) -> str:
    return str((base_dir / Path(value).expanduser()).resolve())


class SceneEntry(_Entry):
    """The built-in artificial scene: `{name: artificial, seed, noise, spacing, cell, query}` (maps.scene)."""

    kind: ClassVar[str] = "scene"
    query: Any = None

    @classmethod
    def _check_suite(cls, entry: dict[str, Any]) -> None:
        if "query" in entry:
            message = "give 'query:' (one instance) or 'queries:' (a suite), not both"
            raise InputError(message, key="maps.artificial.query")

    def scene_options(self) -> dict[str, Any]:
        """The scene's options resolved (defaults filled in, checked), less the suite keys."""
        from slambench.maps.scene import _resolve_options

        return _resolve_options({k: v for k, v in self.source_options().items() if k not in SUITE_KEYS})


class SourceEntry(_Entry):
    """Another registered source (register_source): its options are its own."""

    kind: ClassVar[str] = "source"


class _LogEntry(_Entry):
    """An entry whose scans are a log's: its regional maps, its query suites and its truth mode."""

    is_log: ClassVar[bool] = True
    default_truth: ClassVar[str] = "log"
    truth: Literal["log", "checked"] | None = None
    scan: Any = None  # the query scan's index, checked by the log's source

    @classmethod
    def _check(cls, entry: dict[str, Any]) -> None:
        mode = entry.get("truth", cls.default_truth)
        if mode not in TRUTH_MODES:
            raise InputError(
                f"'truth' must be one of {', '.join(TRUTH_MODES)}, not {mode!r}", key=f"maps.{entry['name']}.truth"
            )
        super()._check(entry)

    @classmethod
    def _check_sequence(cls, entry: dict[str, Any]) -> None:
        if "query_seed" in entry:
            suite_size({**entry, "queries": 1})
        check_sequence_keys(entry)

    @classmethod
    def _check_suite(cls, entry: dict[str, Any]) -> None:
        name = entry["name"]
        if "scan" in entry:
            raise InputError("give 'scan:' (one instance) or 'queries:' (a suite), not both", key=f"maps.{name}.scan")
        if entry.get("holdout", "pass") != "pass":
            raise InputError("a suite holds out each query's whole pass: 'holdout' must be pass", key=f"maps.{name}")

    @property
    def truth_mode(self) -> str:
        return self.truth or self.default_truth

    def loadable(self) -> MapEntry:
        if "truth" not in self._entry:
            return self
        return self.with_entry({k: v for k, v in self._entry.items() if k != "truth"})

    def log_source(self, base_dir: Path) -> tuple[dict[str, Any], Any]:
        """The resolved options (`scan` as given) and the log source (label, digest, graph) of the entry."""
        raise NotImplementedError


class RealEntry(_LogEntry):
    """The built-in `real`: MIT Killian Court's g2o log (maps.killian)."""

    kind: ClassVar[str] = "real"

    def log_source(self, base_dir: Path) -> tuple[dict[str, Any], Any]:
        from slambench.maps.killian import resolve_options

        options = self.source_options()
        return resolve_options({**options, "scan": options.get("scan", 0)}, base_dir)


class DatasetEntry(_LogEntry):
    """A registered dataset (maps.datasets): a corrected CARMEN log read like `real`, its truth checked by default."""

    kind: ClassVar[str] = "dataset"
    default_truth: ClassVar[str] = "checked"

    def log_source(self, base_dir: Path) -> tuple[dict[str, Any], Any]:
        from slambench.maps.logs import resolve_dataset_options

        return resolve_dataset_options(self.name, self.source_options())


class LogEntry(_LogEntry):
    """A CARMEN log: `{name, log: FILE, [poses: G2O], scan: INDEX | queries: N, ...}` (maps.logs)."""

    kind: ClassVar[str] = "log"
    path_keys: ClassVar[tuple[str, ...]] = ("log", "poses")
    log: Any
    poses: Any = None

    def log_source(self, base_dir: Path) -> tuple[dict[str, Any], Any]:
        from slambench.maps.logs import resolve_log_options

        return resolve_log_options(self.name, self.source_options(), base_dir)

    def build(self, base_dir: Path) -> MapData:
        from slambench.maps.logs import log_map

        return log_map(self.name, self.source_options(), base_dir)


class BagEntry(_LogEntry):
    """A ROS bag: `{name, bag: PATH, scan_topic, pose_topic | pose_frames, [map], scan | queries}` (maps.bags)."""

    kind: ClassVar[str] = "bag"
    default_truth: ClassVar[str] = "checked"
    bag: Any
    map: Any = None  # a map_server YAML file or an OccupancyGrid topic of the bag

    @property
    def path_keys(self) -> tuple[str, ...]:  # type: ignore[override]
        return ("bag", "map") if self.map_is_file else ("bag",)

    @property
    def map_is_file(self) -> bool:
        """Whether `map:` names a map_server YAML file rather than an OccupancyGrid topic."""
        return isinstance(self.map, str) and self.map.lower().endswith(ROS_MAP_SUFFIXES)

    @property
    def source_version(self) -> str | None:
        return None if "map" in self._entry else super().source_version

    def log_source(self, base_dir: Path) -> tuple[dict[str, Any], Any]:
        from slambench.maps.bags import resolve_bag_options

        return resolve_bag_options(self.name, self.source_options(), base_dir)

    def build(self, base_dir: Path) -> MapData:
        from slambench.maps.bags import bag_map

        return bag_map(self.name, self.source_options(), base_dir)


class FileEntry(_Entry):
    """A map and a scan from files: `{name, map: PATH, scan: PATH | scans: [PATH, ...], [truth]}` (maps.files)."""

    kind: ClassVar[str] = "files"
    path_keys: ClassVar[tuple[str, ...]] = ("map", "scan")
    map: Any
    scan: Any = None
    scans: Any = None
    truth: Any = None  # the scan's given pose [x, y, alpha], checked by maps.files

    @classmethod
    def _check(cls, entry: dict[str, Any]) -> None:
        if "scans" not in entry:
            super()._check(entry)
            return
        key = f"maps.{entry['name']}.scans"
        for other in ("scan", "truth", *SUITE_KEYS):
            if other in entry:
                raise InputError(f"give 'scans:' (one instance per scan file) without '{other}:'", key=key)
        scans = entry["scans"]
        if not isinstance(scans, list) or not scans or not all(isinstance(scan, str) for scan in scans):
            raise InputError("'scans' must be a non-empty list of scan file paths", key=key)
        stems: dict[str, str] = {}
        for scan in scans:
            stem = Path(scan).stem
            if stem in stems:
                raise InputError(f"{scan} and {stems[stem]} have the same stem {stem!r}; ids must be unique", key=key)
            stems[stem] = scan

    @property
    def source_version(self) -> str | None:
        return None

    @property
    def suite_count(self) -> int:
        return len(self.scans) if self.scans is not None else super().suite_count

    @property
    def instance_id(self) -> str:
        """The scan file's stem."""
        return Path(self.scan).stem if isinstance(self.scan, str) else self.name

    def with_absolute_paths(self, base_dir: Path) -> MapEntry:
        parsed = super().with_absolute_paths(base_dir)
        if self.scans is None:
            return parsed
        return self.with_entry({**parsed.entry, "scans": [_absolute(scan, base_dir) for scan in self.scans]})

    def scan_entries(self) -> list[tuple[str, dict[str, Any]]]:
        """A `scans:` suite's (id, entry) pairs: one per scan file, on the same map; id the file's stem."""
        base = {k: v for k, v in self._entry.items() if k != "scans"}
        return [(Path(scan).stem, {**base, "scan": scan}) for scan in self.scans]

    def build(self, base_dir: Path) -> MapData:
        from slambench.maps.files import load_file_map

        return load_file_map(self.name, self.source_options(), base_dir)


class RosMapEntry(FileEntry):
    """A file map whose map is a ROS map_server YAML and its image (maps.ros)."""

    kind: ClassVar[str] = "ros-map"


def entry_kind(entry: Mapping[str, Any]) -> str | None:
    """The kind of a map entry (a mapping with a name), None for a name no source registers."""
    from slambench.maps.datasets import DATASETS

    if "bag" in entry:  # before `map:`, which a bag entry may give (its map_server map)
        return "bag"
    if "map" in entry:
        is_ros = isinstance(entry["map"], str | Path) and str(entry["map"]).lower().endswith(ROS_MAP_SUFFIXES)
        return "ros-map" if is_ros else "files"
    if "log" in entry:
        return "log"
    name = entry.get("name")
    if name == "artificial":
        return "scene"
    if name == "real":
        return "real"
    if name in DATASETS:
        return "dataset"
    _load_builtin_sources()
    return "source" if name in _SOURCES else None


MapEntry = Annotated[
    Annotated[SceneEntry, Tag("scene")]
    | Annotated[RealEntry, Tag("real")]
    | Annotated[DatasetEntry, Tag("dataset")]
    | Annotated[SourceEntry, Tag("source")]
    | Annotated[FileEntry, Tag("files")]
    | Annotated[RosMapEntry, Tag("ros-map")]
    | Annotated[LogEntry, Tag("log")]
    | Annotated[BagEntry, Tag("bag")],
    Discriminator(entry_kind),
]
_KINDS = {kind.kind: kind for kind in (SceneEntry, RealEntry, DatasetEntry, SourceEntry, FileEntry, RosMapEntry)}
_KINDS |= {kind.kind: kind for kind in (LogEntry, BagEntry)}
_ADAPTER: TypeAdapter[Any] = TypeAdapter(MapEntry)


def parse_entry(entry: str | Mapping[str, Any] | _Entry) -> MapEntry:
    """The typed entry of a map entry (a built-in name, or a mapping with at least `name`); InputError if bad."""
    if isinstance(entry, _Entry):
        return entry
    if isinstance(entry, str):
        entry = {"name": entry}
    if not isinstance(entry, Mapping):
        raise InputError(f"a map entry is a name or a mapping, not {type(entry).__name__}", key="maps")
    name = entry.get("name")
    if not isinstance(name, str) or not name:
        raise InputError("a map entry needs a 'name'", key="maps")
    entry = dict(entry)
    kind = entry_kind(entry)
    if kind is None:
        _Entry._check(entry)  # a suite of an unknown name is refused as a suite of no built-in map
        known = ", ".join(sorted(_SOURCES))
        raise InputError(
            f"unknown map {name!r}; built-in maps are {known}, or give files with 'map:' and 'scan:'", key="maps"
        )
    model = _KINDS[kind]
    prior_mode(entry)  # the common options every kind takes, checked once here
    prior_seed(entry)
    model._check(entry)
    parsed = _ADAPTER.validate_python(entry)
    parsed._entry = entry
    return parsed
