"""Cut the OSM features berthjax reads (coastline, piers/breakwaters/groynes/quays, dams, water
areas) and the nodes they use out of an ``.osm.pbf`` file into a small ``.osm`` XML file — how
``maps/data/kiel.osm`` was made from an OpenStreetMap extract of Kiel's inner fjord.

    pip install osmium   # only for this script
    python experiments/extract_osm.py kiel.pbf maps/data/kiel.osm

The output is OpenStreetMap data: © OpenStreetMap contributors, Open Database License 1.0
(https://www.openstreetmap.org/copyright); keep ``maps/data/ATTRIBUTION.md`` beside it.
"""

from __future__ import annotations

import argparse
from xml.sax.saxutils import quoteattr


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("pbf")
    ap.add_argument("out")
    args = ap.parse_args()
    import osmium

    from berthjax.chart_sources import _osm_classify

    ways, used = [], set()

    class Ways(osmium.SimpleHandler):
        def way(self, w):
            tags = {t.k: t.v for t in w.tags}
            if _osm_classify(tags):
                keep = {k: v for k, v in tags.items() if k in ("natural", "man_made", "waterway", "water", "width", "name")}
                ways.append((w.id, [n.ref for n in w.nodes], keep))
                used.update(n.ref for n in w.nodes)

    Ways().apply_file(args.pbf)
    nodes = {}

    class Nodes(osmium.SimpleHandler):
        def node(self, n):
            if n.id in used and n.location.valid():
                nodes[n.id] = (n.location.lat, n.location.lon)

    Nodes().apply_file(args.pbf)
    box = osmium.io.Reader(args.pbf).header().box()
    with open(args.out, "w", encoding="utf-8") as f:
        f.write("<?xml version='1.0' encoding='UTF-8'?>\n")
        f.write('<osm version="0.6" generator="berthjax experiments/extract_osm.py" '
                'copyright="OpenStreetMap and contributors" attribution="http://www.openstreetmap.org/copyright" '
                'license="http://opendatacommons.org/licenses/odbl/1-0/">\n')
        f.write(f'  <bounds minlon="{box.bottom_left.lon:.7f}" minlat="{box.bottom_left.lat:.7f}" '
                f'maxlon="{box.top_right.lon:.7f}" maxlat="{box.top_right.lat:.7f}"/>\n')
        for nid in sorted(nodes):
            lat, lon = nodes[nid]
            f.write(f'  <node id="{nid}" lat="{lat:.7f}" lon="{lon:.7f}"/>\n')
        for wid, refs, tags in sorted(ways):
            f.write(f'  <way id="{wid}">\n')
            f.writelines(f'    <nd ref="{r}"/>\n' for r in refs)
            f.writelines(f"    <tag k={quoteattr(k)} v={quoteattr(v)}/>\n" for k, v in sorted(tags.items()))
            f.write("  </way>\n")
        f.write("</osm>\n")
    print(f"{len(ways)} ways, {len(nodes)} nodes -> {args.out}")


if __name__ == "__main__":
    main()
