"""An `mcap.writer.Writer` whose chunk index stays small in memory over long recordings.

The MCAP summary needs one ChunkIndex record per chunk, so a writer must keep them until
`finish()`. mcap's Writer keeps each as a Python object with a dict of per-channel offsets:
about 1.3 kB per chunk with our 16 channels. A session closes a chunk every 256 KiB or every
flush (0.5 s), some 20,000 chunks an hour at 500 Hz: 28 MiB of index objects, which was the
whole of the soak's memory growth. Here each ChunkIndex is encoded at once into the bytes the
summary will hold (about 240 B, in one growing buffer), and `finish()` writes those bytes.

mcap offers no hook for this, so `compact_writer` replaces the Writer's private index list with
`EncodedChunkIndexes`, which has the two operations the Writer uses on it: append and iterate.
The file written is byte-for-byte the one the stock Writer writes (tested).
"""

from __future__ import annotations

from typing import IO, Any, Iterator

from mcap.data_stream import RecordBuilder
from mcap.records import ChunkIndex
from mcap.writer import Writer

# the name mangling of Writer.__chunk_indices; checked at construction, so an mcap release that
# renames it fails loudly instead of silently keeping the growing list
_INDEX_ATTRIBUTE = "_Writer__chunk_indices"


class _EncodedRecords:
    """Stands in for the ChunkIndex objects in Writer.finish(): writes their encoded bytes."""

    def __init__(self, data: bytearray):
        self._data = data

    def write(self, builder: RecordBuilder) -> None:
        builder.write(bytes(self._data))


class EncodedChunkIndexes:
    """The chunk index of a file being written, held as the encoded summary records."""

    def __init__(self) -> None:
        self._data = bytearray()
        self._count = 0
        self._builder = RecordBuilder()

    def append(self, index: ChunkIndex) -> None:
        index.write(self._builder)
        self._data += self._builder.end()
        self._count += 1

    def __len__(self) -> int:
        return self._count

    @property
    def nbytes(self) -> int:
        return len(self._data)

    def __iter__(self) -> Iterator[_EncodedRecords]:
        # one item for all records: Writer.finish() only calls write() on each item
        return iter((_EncodedRecords(self._data),) if self._count else ())


def compact_writer(stream: IO[Any], *, writer_class: type = Writer, **options: Any) -> Writer:
    """A `mcap.writer.Writer` (or `writer_class`, a subclass) on `stream` (same options) with
    `EncodedChunkIndexes` as its index."""
    writer = writer_class(stream, **options)
    if not isinstance(getattr(writer, _INDEX_ATTRIBUTE, None), list):
        raise RuntimeError(f"mcap {type(writer).__module__}.Writer has no {_INDEX_ATTRIBUTE} list: this mcap "
                           "release is not supported by hil.host.mcap_writer")
    setattr(writer, _INDEX_ATTRIBUTE, EncodedChunkIndexes())
    return writer


def chunk_index_of(writer: Writer) -> EncodedChunkIndexes:
    """The compact index of a writer made by `compact_writer` (for tests and the soak)."""
    return getattr(writer, _INDEX_ATTRIBUTE)
