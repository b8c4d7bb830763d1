"""A bag directory opened for reading: its checks, rosbags' reader, and one BagError for whatever goes wrong.

A bag is a rosbag2 directory with metadata.yaml (`bag_directory`; a directory with an .mcap file but no
metadata.yaml is an interrupted recording). Messages are read through rosbags (`read_topic`: the MCAP index, in
log-time order) with rosbags' rosbag2 reader (`rosbags_reader`), after rosbags' AnyReader has accepted the bag's
message definitions (each parses and hashes to its digest: once per distinct set of definitions, as that check
parses them into a new typestore, most of the cost of opening a small bag). Whatever rosbags, mcap and the YAML
parser raise on a damaged bag becomes one BagError (`bag_errors`) saying what `irb-bag recover` can do about it
(`recover_hint`: it is suggested only when an intact chunk is left to rebuild from).
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import McapError
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag2 import Reader, ReaderError
from rosbags.serde import SerdeError
from rosbags.typesys import TypesysError

from irb_bags.cdr import TYPESTORE
from irb_bags.errors import BagError, one_line
from irb_bags.mcap_scan import McapScan

# What rosbags, mcap and the YAML parser raise on unreadable input (plus the OS, struct and allocation errors of
# truncated or damaged data; rosbags asserts on some impossible index entries).
READ_ERRORS = (AnyReaderError, ReaderError, SerdeError, TypesysError, McapError, yaml.YAMLError, OSError,
               struct.error, ValueError, KeyError, TypeError, IndexError, EOFError, OverflowError, MemoryError,
               AssertionError)
_YAML_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)  # libyaml's parser when PyYAML has it (the same
# safe loading, ten times faster)
_ACCEPTED_DEFINITIONS: dict[tuple[Any, ...], None] = {}  # the sets of message definitions AnyReader has accepted
_MOST_DEFINITIONS = 64  # sets kept (a bag of the suite has one of a few)


def bag_directory(path: str | Path) -> Path:
    """`path` as a bag directory with metadata.yaml, else BagError saying what is wrong."""
    directory = Path(path)
    if not directory.exists():
        raise BagError(f'{directory}: no such bag directory')
    if not directory.is_dir():
        raise BagError(f'{directory}: not a directory (a rosbag2 bag is a directory with metadata.yaml)')
    if not (directory / 'metadata.yaml').is_file():
        if any(directory.glob('*.mcap')):
            raise BagError(f'{directory}: no metadata.yaml, an interrupted recording? {recover_hint(directory)}')
        raise BagError(f'{directory}: no metadata.yaml, not a rosbag2 bag')
    return directory


def recover_hint(directory: Path) -> str:
    """What `irb-bag recover` can do for an unreadable bag; it is suggested only when it has intact data to use."""
    intact = 0
    for file in sorted(directory.glob('*.mcap')):
        with suppress(OSError):
            intact += sum(map(len, McapScan(file, salvage=True).batches()))
    if intact:
        return f'`irb-bag recover {directory}` rebuilds a bag from the {intact} messages of its intact chunks'
    return 'no intact MCAP chunk is left, so `irb-bag recover` cannot rebuild it'


def latest_bag(root: str | Path) -> Path:
    """The bag directory under `root` completed last (by its metadata.yaml); a recording still open (no
    metadata.yaml yet) does not count."""
    directory = Path(root)
    completed = [meta for meta in directory.glob('*/metadata.yaml') if meta.is_file()] if directory.is_dir() else []
    if not completed:
        raise BagError(f'{directory}: no complete bag (a directory with metadata.yaml) yet')
    return max(completed, key=lambda meta: (meta.stat().st_mtime_ns, meta.parent.name)).parent


@contextmanager
def bag_errors(directory: Path) -> Iterator[None]:
    """Turn what rosbags raises on a damaged bag into a BagError (with what recover can do about it)."""
    try:
        yield
    except BagError:  # already one line about this bag (a BagError is a ValueError, one of READ_ERRORS)
        raise
    except READ_ERRORS as error:
        raise BagError(f'{directory}: unreadable bag ({one_line(error)}); {recover_hint(directory)}') from None


def read_metadata(directory: Path) -> dict[str, Any]:
    """The rosbag2_bagfile_information of a bag's metadata.yaml; OSError, yaml.YAMLError, KeyError or TypeError
    when it cannot be read."""
    return yaml.load((directory / 'metadata.yaml').read_text(), Loader=_YAML_LOADER)['rosbag2_bagfile_information']


@contextmanager
def rosbags_reader(directory: Path) -> Iterator[Reader]:
    """rosbags' rosbag2 reader of bag `directory`, open, once rosbags' AnyReader accepts the bag's message
    definitions (the connections' types, definitions and digests, in order: what AnyReader checks besides opening
    this reader). That check runs once per distinct set of definitions; READ_ERRORS when the bag is unreadable."""
    with Reader(directory) as reader:
        definitions = tuple((c.msgtype, c.msgdef, c.digest) for c in reader.connections)
        if definitions not in _ACCEPTED_DEFINITIONS:
            with AnyReader([directory], default_typestore=TYPESTORE):
                pass
            if len(_ACCEPTED_DEFINITIONS) >= _MOST_DEFINITIONS:
                _ACCEPTED_DEFINITIONS.clear()
            _ACCEPTED_DEFINITIONS[definitions] = None
        yield reader


def read_topic(path: str | Path, topic: str) -> list[bytes]:
    """The CDR bytes of every message on `topic`, in log-time order."""
    directory = bag_directory(path)
    with bag_errors(directory), rosbags_reader(directory) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        if not connections:
            topics = ', '.join(sorted({c.topic for c in reader.connections})) or 'none'
            raise BagError(f'{directory}: no topic {topic} in the bag (topics: {topics})')
        return [bytes(raw) for _, _, raw in reader.messages(connections=connections)]
