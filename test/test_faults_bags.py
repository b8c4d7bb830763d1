"""Fault injection, bags: byte flips at many seeded offsets, overwritten bursts, truncation at many offsets,
zero-byte and random files, a missing metadata.yaml, a bag holding two runs.

For every damaged bag, `bag_info` (irb-bag info), `read_joint_run` and `recover_bag` (irb-bag recover) either
succeed with data that is a subset of the original messages, byte for byte (so it decodes: no garbage), or
fail with a one-line BagError (exit 2 from the CLIs), never a traceback, never success with an unreadable
bag. The base bag has chunks of a known size, so the data a fault may cost is bounded in chunks. The Python API
runs the many-offset loops; the CLIs run as processes for a handful of cases.
"""

from __future__ import annotations

import shutil
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fault_table import record
from mcap.reader import make_reader
from test_bags import chunk_offsets, chunked_bag, damage, two_run_bag

from irb_bags import JOINT_STATES, BagError, bag_info, read_joint_run, recover_bag
from irb_common.processes import find_executable

pytestmark = pytest.mark.faults

SAMPLES, PER_CHUNK = 150, 15  # samples of the base bag; samples a chunk (3 messages each: state, command, reference)
CHUNK_MESSAGES = 3 * PER_CHUNK
NS = 1_000_000_000


@pytest.fixture(scope='module')
def base(tmp_path_factory) -> dict:
    """The base bag, its messages as (topic, log time, bytes), its joint_6 samples by stamp, and its size."""
    root = tmp_path_factory.mktemp('faults-bags')
    bag = chunked_bag(root / 'good', SAMPLES, PER_CHUNK, seed=21)
    messages = set(raw(bag))
    run = read_joint_run(bag)
    samples = {round(t * NS): (q, qd, u) for t, q, qd, u in zip(run.t, run.q, run.qd, run.u, strict=True)}
    assert len(messages) == 3 * SAMPLES and len(chunk_offsets(bag)) == SAMPLES // PER_CHUNK
    return {'bag': bag, 'messages': messages, 'samples': samples, 'size': next(bag.glob('*.mcap')).stat().st_size,
            'root': root}


def raw(bag: Path) -> list[tuple[str, int, bytes]]:
    """(topic, log time, bytes) of every message, read by mcap's indexed reader (chunk CRCs checked)."""
    (mcap_file,) = bag.glob('*.mcap')
    with mcap_file.open('rb') as stream:
        reader = make_reader(stream, validate_crcs=True)
        return [(channel.topic, message.log_time, bytes(message.data))
                for _, channel, message in reader.iter_messages(log_time_order=False)]


def one_line(error: BagError) -> str:
    text = str(error)
    assert text and '\n' not in text, text
    return text


class Outcomes:
    """What the three entry points did over the instances of one case group, and the worst loss of recover."""

    def __init__(self) -> None:
        self.counts: Counter = Counter()
        self.worst_lost = 0
        self.tried = 0

    def attempt(self, name: str, call: Callable[[], Any]) -> Any:
        """call(), or None after counting '`name` refused' when it raised a one-line BagError."""
        try:
            return call()
        except BagError as error:
            one_line(error)
            self.counts[f'{name} refused'] += 1
            return None

    def judge(self, bag: Path, base: dict, out: Path) -> int | None:
        """Run info, read_joint_run and recover on `bag`, assert the contract; the messages recover lost
        (None when it refused)."""
        self.tried += 1
        info = self.attempt('info', lambda: bag_info(bag))
        if info is not None:
            assert set(raw(bag)) <= base['messages'], 'info accepted a bag whose messages are not the originals'
            assert info['message_count'] <= len(base['messages'])
            self.counts['info ok'] += 1
        run = self.attempt('read', lambda: read_joint_run(bag))
        if run is not None:
            for t, q, qd, u in zip(run.t, run.q, run.qd, run.u, strict=True):
                assert base['samples'][round(t * NS)] == (q, qd, u), 'read_joint_run returned a sample never written'
            self.counts['read ok' if len(run) == SAMPLES else 'read subset'] += 1
        recovery = self.attempt('recover', lambda: recover_bag(bag, out))
        if recovery is None:
            assert not out.exists(), 'a refused recovery leaves nothing behind'
            return None
        kept = raw(recovery.path)
        assert kept and set(kept) <= base['messages'], 'recover kept a message that is not an original'
        assert len(set(kept)) == len(kept) == sum(recovery.kept.values())
        lost = len(base['messages']) - len(kept)
        self.worst_lost = max(self.worst_lost, lost)
        self.counts['recover subset' if lost else 'recover all'] += 1
        return lost

    def outcome(self) -> str:
        order = ('info ok', 'info refused', 'read ok', 'read subset', 'read refused', 'recover all', 'recover subset',
                 'recover refused')
        return ', '.join(f'{self.counts[key]} {key}' for key in order if self.counts[key]) + ', 0 garbage'


def test_single_byte_flips_cost_at_most_one_chunk(base) -> None:
    rng = np.random.default_rng(2026)
    offsets = np.sort(rng.choice(base['size'], 200, replace=False))
    outcomes = Outcomes()
    for k, offset in enumerate(offsets.tolist()):
        bag = damage(base['bag'], base['root'] / f'flip-{k}', [offset], rng)
        lost = outcomes.judge(bag, base, base['root'] / f'flip-{k}-out')
        assert lost is not None and lost <= CHUNK_MESSAGES, (offset, lost)
        shutil.rmtree(bag)
    # Nearly every byte is inside a chunk, under its CRC: info refuses those bags.
    assert outcomes.counts['info refused'] >= 0.8 * len(offsets), outcomes.counts
    record(group='bags', case='one byte flipped at 200 seeded offsets of a 10-chunk .mcap', tried=outcomes.tried,
           outcome=outcomes.outcome(), lost=f'<= 1 chunk (worst {outcomes.worst_lost} of {len(base["messages"])} '
           'messages)', bound=f'recover keeps all but <= 1 chunk ({CHUNK_MESSAGES} messages); kept = originals')


def test_overwritten_bursts_cost_only_the_chunks_they_hit(base) -> None:
    rng = np.random.default_rng(8)
    chunks = chunk_offsets(base['bag'])
    outcomes = Outcomes()
    for k in range(20):
        offsets = rng.integers(0, base['size'], 20)  # 20 random bytes
        bag = damage(base['bag'], base['root'] / f'burst-{k}', offsets, rng)
        lost = outcomes.judge(bag, base, base['root'] / f'burst-{k}-out')
        hit = sum(any(start <= o < end for o in offsets) for start, end in chunks)
        assert (lost is None and hit == len(chunks)) or (lost is not None and lost <= hit * CHUNK_MESSAGES), (hit, lost)
        shutil.rmtree(bag)
    assert outcomes.counts['info ok'] == 0, 'a bag with 20 changed bytes is never passed as sound'
    record(group='bags', case='20 random bytes overwritten, 20 seeds', tried=outcomes.tried,
           outcome=outcomes.outcome(), lost=f'the chunks hit (worst {outcomes.worst_lost} messages)',
           bound='recover loses <= the chunks hit; info never exits 0')


def test_truncation_keeps_exactly_the_complete_chunks(base) -> None:
    rng = np.random.default_rng(3)
    chunks = chunk_offsets(base['bag'])
    cuts = np.sort(rng.choice(np.arange(1, base['size']), 60, replace=False)).tolist()
    outcomes = Outcomes()
    for k, cut in enumerate(cuts):
        bag = base['root'] / f'cut-{k}'
        shutil.copytree(base['bag'], bag)
        with next(bag.glob('*.mcap')).open('r+b') as stream:
            stream.truncate(cut)
        lost = outcomes.judge(bag, base, base['root'] / f'cut-{k}-out')
        complete = sum(end <= cut for _, end in chunks)
        expected = len(base['messages']) - complete * CHUNK_MESSAGES
        assert (lost is None and complete == 0) or lost == expected, (cut, complete, lost)
        shutil.rmtree(bag)
    assert outcomes.counts['info ok'] == 0 and outcomes.counts['read ok'] == 0, 'a cut bag is never passed as sound'
    record(group='bags', case='.mcap truncated at 60 seeded offsets (metadata.yaml kept)', tried=outcomes.tried,
           outcome=outcomes.outcome(), lost=f'the chunk cut and all after it (worst {outcomes.worst_lost})',
           bound='recover keeps exactly the complete chunks; none complete: refused')


@pytest.mark.parametrize('kind', ['zero-byte', 'zero-byte, no metadata.yaml', 'random bytes'])
def test_empty_and_garbage_files_are_refused(base, kind) -> None:
    bag = base['root'] / kind.replace(' ', '_').replace(',', '')
    shutil.copytree(base['bag'], bag)
    mcap_file = next(bag.glob('*.mcap'))
    mcap_file.write_bytes(np.random.default_rng(4).bytes(base['size']) if kind == 'random bytes' else b'')
    if 'no metadata' in kind:
        (bag / 'metadata.yaml').unlink()
    outcomes = Outcomes()
    assert outcomes.judge(bag, base, base['root'] / f'{bag.name}-out') is None
    assert outcomes.counts == {'info refused': 1, 'read refused': 1, 'recover refused': 1}
    with pytest.raises(BagError) as raised:
        bag_info(bag)
    text = one_line(raised.value)
    assert 'cannot rebuild it' in text and 'rebuilds' not in text, 'recover is not suggested when it cannot help'
    record(group='bags', case=f'{kind} .mcap', tried=1, outcome=outcomes.outcome(), lost='everything (nothing intact)',
           bound='refused with one line; recover not suggested')


def test_missing_metadata_is_rebuilt_without_loss(base) -> None:
    bag = base['root'] / 'no-metadata'
    shutil.copytree(base['bag'], bag)
    (bag / 'metadata.yaml').unlink()
    outcomes = Outcomes()
    assert outcomes.judge(bag, base, base['root'] / 'no-metadata-out') == 0
    with pytest.raises(BagError, match='interrupted recording.*irb-bag recover .* rebuilds a bag from the 450 mes'):
        bag_info(bag)
    record(group='bags', case='metadata.yaml missing', tried=1, outcome=outcomes.outcome(), lost='0 messages',
           bound='recover keeps every message')


def test_two_runs_are_read_split(base) -> None:
    bag = two_run_bag(base['root'] / 'two-runs', (1000, 1500))
    run = read_joint_run(bag)
    assert (run.run, len(run), len(run.runs)) == (1, 1500, 2) and len(run.warnings) == 1
    info = bag_info(bag)
    assert [(r.start, r.stop) for r in info['topics'][JOINT_STATES]['runs']] == [(0, 1000), (1000, 2500)]
    recovery = recover_bag(bag, base['root'] / 'two-runs-out')
    assert recovery.kept == {JOINT_STATES: 2506} and recovery.problems == (), 'the hand-shake repeats kept too'
    record(group='bags', case='two runs in one bag (sim_node restarted)', tried=1,
           outcome='info lists 2 runs; read_joint_run reads the longest with a warning; recover keeps all',
           lost='0 messages', bound='runs split at the stamp that goes back')


def test_the_clis_exit_2_with_one_line(base, run_process) -> None:
    flipped = damage(base['bag'], base['root'] / 'cli-flipped', [base['size'] // 2])
    empty = base['root'] / 'cli-empty'
    shutil.copytree(base['bag'], empty)
    next(empty.glob('*.mcap')).write_bytes(b'')
    cases = [(['info', str(flipped)], 2), (['recover', str(flipped)], 0), (['info', str(empty)], 2),
             (['recover', str(empty)], 2), (['info', str(two_run_bag(base['root'] / 'cli-two'))], 0)]
    for args, code in cases:
        result = run_process([find_executable('irb-bag'), *args], capture_output=True, text=True, timeout=120)
        assert result.returncode == code and 'Traceback' not in result.stderr, (args, result.stderr)
        if code:
            assert result.stdout == '' and result.stderr.count('\n') == 1, (args, result.stderr)
    recovered = flipped.with_name(flipped.name + '-recovered')
    assert set(raw(recovered)) <= base['messages']
    record(group='bags', case='irb-bag info / recover as processes (flipped, zero-byte, two runs)', tried=len(cases),
           outcome='exit 2 with one line on stderr when refused, exit 0 otherwise; no traceback', lost='-',
           bound='exit codes and one-line errors')
