"""The overlay's batched message writer writes the bytes `Writer.add_message` writes."""

import io

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from hil.host.mcap_batch import BatchWriter, add_messages
from hil.host.mcap_writer import compact_writer


def _file(batched: bool, messages, chunk_size: int) -> bytes:
    stream = io.BytesIO()
    writer = compact_writer(stream, chunk_size=chunk_size, compression=CompressionType.ZSTD)
    writer.start(profile="", library="test")
    schema = writer.register_schema("s", "jsonschema", b"{}")
    channels = [writer.register_channel(f"/t{k}", "json", schema) for k in range(3)]
    rows = [(channels[c], log, pub, seq, data) for c, log, pub, seq, data in messages]
    if batched:
        add_messages(writer, rows)
    else:
        for c, log, pub, seq, data in rows:
            writer.add_message(c, log_time=log, data=data, publish_time=pub, sequence=seq)
    writer.finish()
    return stream.getvalue()


def test_batched_messages_are_byte_for_byte_the_writers_over_many_chunks():
    rng = np.random.default_rng(5)
    n = 5000
    log = np.cumsum(rng.integers(0, 3_000_000, n)) + 10**18  # repeated and out-of-order-free times
    log[100:110] = log[100]  # equal log times
    messages = [(int(rng.integers(0, 3)), int(log[i]), int(log[i] - 7), i % 2**32,
                 b'{"v":' + str(float(rng.normal())).encode() + b"}" * int(rng.integers(1, 40))) for i in range(n)]
    stock, batched = _file(False, messages, 4096), _file(True, messages, 4096)
    assert stock == batched
    assert stock.count(b"\x06") > 20  # many chunks (opcode 6), so the chunk hand-over is exercised


def test_an_unchunked_writer_takes_the_stock_path():
    stream = io.BytesIO()
    writer = Writer(stream, use_chunking=False)
    writer.start(profile="", library="test")
    ch = writer.register_channel("/t", "json", 0)
    add_messages(writer, [(ch, 1, 1, 0, b"{}"), (ch, 2, 2, 1, b"{}")])
    writer.finish()
    stock = io.BytesIO()
    w2 = Writer(stock, use_chunking=False)
    w2.start(profile="", library="test")
    ch = w2.register_channel("/t", "json", 0)
    w2.add_message(ch, log_time=1, data=b"{}", publish_time=1, sequence=0)
    w2.add_message(ch, log_time=2, data=b"{}", publish_time=2, sequence=1)
    w2.finish()
    assert stream.getvalue() == stock.getvalue()


def _messages(n: int, seed: int):
    rng = np.random.default_rng(seed)
    log = np.cumsum(rng.integers(0, 3_000_000, n)) + 10**18
    return [(int(rng.integers(0, 3)), int(log[i]), int(log[i] - 7), i % 2**32,
             b'{"v":' + str(float(rng.normal())).encode() + b"}" * int(rng.integers(1, 400))) for i in range(n)]


def _writer_file(writer_class, batches, chunk_size: int, **options) -> bytes:
    stream = io.BytesIO()
    writer = compact_writer(stream, writer_class=writer_class, chunk_size=chunk_size, **options)
    writer.start(profile="", library="test")
    schema = writer.register_schema("s", "jsonschema", b"{}")
    channels = [writer.register_channel(f"/t{k}", "json", schema) for k in range(3)]
    for batch in batches:
        if writer_class is Writer:
            for c, log, pub, seq, data in batch:
                writer.add_message(channels[c], log_time=log, data=data, publish_time=pub, sequence=seq)
        else:
            add_messages(writer, [(channels[c], log, pub, seq, data) for c, log, pub, seq, data in batch])
    writer.finish()
    return stream.getvalue()


def test_batches_of_any_size_and_messages_longer_than_a_chunk_give_the_writers_bytes():
    messages = _messages(3000, 9)
    cuts = [0, 1, 2, 50, 51, 700, 2999, 3000]  # batches of 1, 1, 48, 1, 649, 2299, 1 messages
    batches = [messages[a:b] for a, b in zip(cuts, cuts[1:])]
    stock = _writer_file(Writer, batches, 1024, compression=CompressionType.ZSTD)
    # the replicated chunk closing at zstd's default level (3) is the stock Writer's byte for byte
    assert _writer_file(BatchWriter, batches, 1024, zstd_level=3) == stock


def test_the_level_1_overlay_file_reads_back_with_its_crcs_checked():
    messages = _messages(2000, 3)
    data = _writer_file(BatchWriter, [messages[:900], messages[900:]], 4096)
    reader = make_reader(io.BytesIO(data), validate_crcs=True)
    got = [(m.log_time, m.publish_time, m.sequence, m.data) for _s, _c, m in reader.iter_messages(log_time_order=False)]
    assert got == [(log, pub, seq, d) for _c, log, pub, seq, d in messages]
    summary = reader.get_summary()
    assert summary.statistics.message_count == 2000 and summary.statistics.chunk_count > 10
    assert all(ci.compression == "zstd" for ci in summary.chunk_indexes)
