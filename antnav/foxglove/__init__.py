"""antnav in Foxglove: the message mapping, the live bridge and the MCAP export (docs/foxglove.md).

- `mapping`: one table of pure functions, antnav message -> Foxglove well-known schema (protobuf)
  and every type's JSON form with its JSON Schema;
- `goals`: what a viewer may publish (the goal topic) and how it becomes an antnav `Goal`;
- `service`: `antnav foxglove`, the live bridge, a thin service shell over foxglove-sdk's
  WebSocket server;
- `export`: `antnav export foxglove IN OUT`, the same mapping written to a new MCAP file.
"""
