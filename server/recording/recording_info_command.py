"""``python -m server.recording.recording_info_command FILE…``: a recording's channels, schemas and message counts,
read with the ``mcap`` package's own reader (the summary section; a file without one, its writer killed, is
read record by record up to its last complete chunk)."""

from __future__ import annotations

import sys
from collections import Counter


def channel_table(path: str) -> str:
    from mcap.reader import make_reader

    from server.recording.recording_reader import read_recording

    with open(path, "rb") as f:
        try:
            summary = make_reader(f).get_summary()
        except Exception:  # no summary or footer: the writer did not finish
            summary = None
    lines = [path]
    if summary is not None and summary.statistics is not None:
        counts = summary.statistics.channel_message_counts
        schemas = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        topics = {c.topic: counts.get(cid, 0) for cid, c in summary.channels.items()}
        lines.append(
            f"  finished file (mcap summary): {summary.statistics.message_count} messages, "
            f"{summary.statistics.chunk_count} chunks"
        )
    else:
        rec = read_recording(path)
        topics = Counter(rec.counts)
        schemas = rec.schemas
        lines.append(f"  no summary (writer killed): read up to its last chunk, {sum(topics.values())} messages")
    for topic in sorted(topics):
        lines.append(f"  {topic:28s} {schemas.get(topic, ''):26s} {topics[topic]:>8d}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    for path in argv if argv is not None else sys.argv[1:]:
        print(channel_table(path))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
