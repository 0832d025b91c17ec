"""Writes one intersection's map JSON and signal heads with the i2xsim found on PYTHONPATH.

Run as a script by quant.maps, with PYTHONPATH at the sim/ folder of the revision that built the
dataset (a revision other than the checkout's own is extracted by `git archive`), so it only uses
the i2xsim calls every revision has: make_intersection, network.{build_net, read_net,
signal_links, build_map, stop_line_heads}, mapjson.write.

    python3 sim_map.py GEOMETRY VARIANT SEED OUT.json   (heads go to OUT.json.heads.json)
"""
import json
import sys
import tempfile
from pathlib import Path


def main(argv):
    from i2xsim import mapjson, network
    from i2xsim.intersections import make_intersection

    geometry, variant, seed, out = argv[0], int(argv[1]), int(argv[2]), Path(argv[3])
    inter = make_intersection(geometry, variant, seed)
    with tempfile.TemporaryDirectory(prefix="quant_map_") as work:
        net = network.read_net(network.build_net(inter, Path(work)))
        links = network.signal_links(inter, net)
        map_data, extra = network.build_map(inter, net, links)
        heads = network.stop_line_heads(inter, net, links)
    mapjson.write(map_data, out, inter.intersection_id, extra)
    rows = [{"position": [float(h["position"][0]), float(h["position"][1])], "direction": int(h["direction"]),
             "lane_id": h["lane_id"]} for h in heads]
    Path(f"{out}.heads.json").write_text(json.dumps(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
