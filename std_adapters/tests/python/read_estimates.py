"""Reads an MCAP file with the official Python packages (`mcap`, `mcap-protobuf-support`)
and prints, as JSON, what an independent reader sees: the profile, each channel's topic,
schema name, schema encoding and message encoding, the message count per topic, and the
decoded poses of /estimate/pose. Used by std_adapters/tests/mcap_python.rs.

    python read_estimates.py FILE.mcap
"""
import json
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def main():
    with open(sys.argv[1], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        channels = {
            c.topic: {
                "schema": summary.schemas[c.schema_id].name,
                "schema_encoding": summary.schemas[c.schema_id].encoding,
                "message_encoding": c.message_encoding,
            }
            for c in summary.channels.values()
        }
        counts, poses, clouds = {}, [], []
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == "/estimate/pose":
                p, q = decoded.pose.position, decoded.pose.orientation
                poses.append([message.log_time, decoded.frame_id, p.x, p.y, p.z, q.x, q.y, q.z, q.w])
            if channel.topic == "/lidar/points":
                clouds.append([decoded.point_stride, [f.name for f in decoded.fields], len(decoded.data)])
    print(json.dumps({"profile": header.profile, "channels": channels, "counts": counts,
                      "poses": poses, "clouds": clouds}))


if __name__ == "__main__":
    main()
