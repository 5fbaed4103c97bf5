/* groundplanner mission page (MIT, part of groundplanner): draws the JSON in #gp-data with Leaflet
   and plain SVG charts. No network request is made unless the user switches the basemap on. */
(function () {
  "use strict";
  var D = JSON.parse(document.getElementById("gp-data").textContent);
  var SVGNS = "http://www.w3.org/2000/svg";

  function el(tag, attrs, text) {
    var e = document.createElement(tag);
    for (var k in attrs || {}) e.setAttribute(k, attrs[k]);
    if (text !== undefined && text !== null) e.textContent = String(text);
    return e;
  }
  function svg(tag, attrs) {
    var e = document.createElementNS(SVGNS, tag);
    for (var k in attrs || {}) e.setAttribute(k, attrs[k]);
    return e;
  }
  function esc(s) {
    return String(s === null || s === undefined ? "" : s).replace(/[&<>"']/g, function (c) {
      return { "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" }[c];
    });
  }
  function fmt(v, nd) { return (v === null || v === undefined) ? "-" : Number(v).toFixed(nd); }
  // a figure the check reports under a name we do not know in advance (e.g. a confidence band):
  // energies (name ending in _j) in kJ, pairs as ranges, objects as "name value" lists
  function figure(name, v) {
    if (v === null || v === undefined) return "-";
    if (typeof v === "number") return /_j$/.test(name) ? kj(v) : String(+v.toPrecision(4));
    if (Array.isArray(v)) return v.map(function (x) { return figure(name, x); }).join(v.length === 2 ? " to " : ", ");
    if (typeof v === "object") return Object.keys(v).map(function (k) { return label(k) + " " + figure(k, v[k]); }).join(", ");
    return String(v);
  }
  function label(name) { return name.replace(/_(j|s|m|w)$/, "").replace(/_/g, " "); }
  function kj(j) { return (j === null || j === undefined) ? "-" : (j / 1000).toFixed(2) + " kJ"; }
  // rings travel as integer microdegrees: first point, then differences
  function dec(code) {
    var out = [], la = 0, lo = 0;
    for (var i = 0; i + 1 < code.length; i += 2) { la += code[i]; lo += code[i + 1]; out.push([la / 1e6, lo / 1e6]); }
    return out;
  }
  // colour ramps: stops of (t, r, g, b)
  function ramp(stops) {
    return function (t) {
      t = Math.max(0, Math.min(1, isFinite(t) ? t : 0));
      for (var i = 1; i < stops.length; i++) {
        if (t <= stops[i][0]) {
          var a = stops[i - 1], b = stops[i], u = (t - a[0]) / (b[0] - a[0] || 1);
          return "rgb(" + [1, 2, 3].map(function (c) { return Math.round(a[c] + u * (b[c] - a[c])); }).join(",") + ")";
        }
      }
      var s = stops[stops.length - 1];
      return "rgb(" + s[1] + "," + s[2] + "," + s[3] + ")";
    };
  }
  var heightRamp = ramp([[0, 255, 255, 204], [0.25, 161, 218, 180], [0.5, 65, 182, 196], [0.75, 34, 94, 168], [1, 12, 44, 132]]);
  var trackRamp = ramp([[0, 84, 39, 143], [0.35, 197, 27, 138], [0.7, 227, 26, 28], [1, 253, 141, 60]]);
  function gradient(f) {
    var s = [];
    for (var i = 0; i <= 10; i++) s.push(f(i / 10) + " " + (i * 10) + "%");
    return "linear-gradient(to right," + s.join(",") + ")";
  }

  document.title = D.title;
  document.getElementById("gp-title").textContent = D.title;

  // ------------------------------------------------------------------ map
  var map = L.map("map", { zoomSnap: 0.25, maxZoom: 22, preferCanvas: false });
  // a view before any layer: layers are then drawn as they are added (fitBounds below)
  map.setView(D.home.ll, 15);
  map.attributionControl.setPrefix("Leaflet");
  L.control.scale({ imperial: false }).addTo(map);
  var canvas = L.canvas({ padding: 0.3 });
  var bounds = L.latLngBounds([]);
  var layers = [];  // {name, layer, swatch, extra, on}
  function addLayer(name, layer, swatch, extra, on) {
    layers.push({ name: name, layer: layer, swatch: swatch, extra: extra, on: on !== false });
    if (on !== false) layer.addTo(map);
  }
  var counts = { buildings: 0, items: 0, track: 0 };

  // basemap: off until asked for; its attribution is shown with it
  var basemap = L.tileLayer("https://tile.openstreetmap.org/{z}/{x}/{y}.png", {
    maxZoom: 22, maxNativeZoom: 19,
    attribution: '&copy; <a href="https://www.openstreetmap.org/copyright">OpenStreetMap</a> contributors'
  });

  // buildings: one canvas layer, simplified by Leaflet at low zoom (smoothFactor)
  var B = D.buildings;
  if (B && B.id.length) {
    var hmax = Math.max.apply(null, B.h.concat([1]));
    var hmin = Math.min.apply(null, B.h);
    var bgrp = L.featureGroup();
    var circ = {};
    (B.circles || []).forEach(function (c) { circ[c[0]] = c; });
    for (var i = 0; i < B.id.length; i++) {
      var style = { renderer: canvas, color: "#3a3a3a", weight: 0.6, fillColor: heightRamp(B.h[i] / hmax),
                    fillOpacity: 0.8, smoothFactor: 1.5, gpIndex: i };
      var lyr;
      if (circ[i]) {
        lyr = L.circle([circ[i][1], circ[i][2]], L.extend({ radius: circ[i][3] }, style));
        bounds.extend(L.latLng(circ[i][1], circ[i][2]).toBounds(2 * circ[i][3]));
      } else {
        lyr = L.polygon(B.rings[i].map(dec), style);
        bounds.extend(lyr.getBounds());
      }
      bgrp.addLayer(lyr);
      counts.buildings++;
    }
    bgrp.bindTooltip(function (l) {
      var k = l.options.gpIndex;
      return "building " + esc(B.id[k]) + ": " + fmt(B.h[k], 1) + " m";
    }, { sticky: true });
    addLayer("buildings (" + B.id.length + ") by height", bgrp, null,
             '<div class="gp-bar" style="background:' + gradient(heightRamp) + '"></div>' +
             '<div class="gp-barlab"><span>' + fmt(Math.min(0, hmin), 0) + ' m</span><span>' + fmt(hmax, 0) + ' m</span></div>');
  }
  if (D.area && D.area.length) {
    var area = L.polygon(D.area.map(dec), { color: "#2e7d32", weight: 1.5, dashArray: "6 4", fill: false, interactive: false });
    addLayer("flight area", area, "border:2px dashed #2e7d32");
    bounds.extend(area.getBounds());
  }
  if (D.nofly && D.nofly.length) {
    var nf = L.featureGroup();
    D.nofly.forEach(function (z) {
      L.polygon(z.rings.map(dec), { color: "#c62828", weight: 1.2, fillColor: "#e53935", fillOpacity: 0.25 })
        .bindTooltip("no-fly zone " + esc(z.id) + ": " + fmt(z.floor_m, 0) + " m to " +
                     (z.ceiling_m === null ? "any height" : fmt(z.ceiling_m, 0) + " m"), { sticky: true })
        .addTo(nf);
    });
    addLayer("no-fly zones (" + D.nofly.length + ")", nf, "background:rgba(229,57,53,0.35);border-color:#c62828");
  }
  if (D.fence && D.fence.length) {
    var fg = L.featureGroup();
    D.fence.forEach(function (f, k) {
      // not interactive: an exclusion covers the building it keeps the vehicle away from, whose
      // id and height must stay readable on hover
      var opts = f.inclusion ? { color: "#ef6c00", weight: 2, dashArray: "2 5", fill: false, interactive: false }
                             : { color: "#ef6c00", weight: 1.2, dashArray: "3 3", fillColor: "#ffb74d", fillOpacity: 0.15, interactive: false };
      fg.addLayer(L.polygon(dec(f.ring), opts));  // a circle's ring too: its bounds need no map
    });
    var nin = D.fence.filter(function (f) { return f.inclusion; }).length;
    addLayer("geofence: " + nin + " inclusion, " + (D.fence.length - nin) + " exclusion", fg, "border:2px dotted #ef6c00;background:rgba(255,183,77,0.3)");
    fg.eachLayer(function (l) { bounds.extend(l.getBounds()); });
  }
  if (D.route) {
    var R = D.route, rpts = [];
    for (var r = 0; r < R.lat.length; r++) rpts.push([R.lat[r] / 1e6, R.lon[r] / 1e6]);
    var rl = L.polyline(rpts, { color: "#1565c0", weight: 2.5, dashArray: "8 6", opacity: 0.9 });
    rl.bindTooltip("planned route (" + esc(R.planner) + "), " + rpts.length + " vertices", { sticky: true });
    addLayer("planned route" + (R.planner ? " (" + esc(R.planner) + ")" : ""), rl, "border:0;border-top:3px dashed #1565c0;height:0");
    bounds.extend(rl.getBounds());
  }

  // flown track, coloured by a chosen quantity
  var T = D.track, trackGroup = L.featureGroup(), trackLL = [], trackMode = "gs";
  var trackRange = {};
  var MODES = { gs: ["ground speed", "m/s"], p: ["power", "W"] };
  function rangeOf(a) {
    var lo = Infinity, hi = -Infinity;
    for (var i = 0; i < a.length; i++) {
      if (a[i] === null) continue;  // a value the playback could not give: a gap
      if (a[i] < lo) lo = a[i];
      if (a[i] > hi) hi = a[i];
    }
    if (lo === Infinity) return [0, 1];
    return [lo, hi > lo ? hi : lo + 1];
  }
  function drawTrack() {
    trackGroup.clearLayers();
    var v = T[trackMode], rg = trackRange[trackMode], NB = 16;
    var run = [trackLL[0]], bin = -1;
    for (var k = 1; k < trackLL.length; k++) {
      var b = Math.min(NB - 1, Math.floor(NB * (v[k] - rg[0]) / (rg[1] - rg[0])));
      if (bin >= 0 && b !== bin) {
        L.polyline(run, { color: trackRamp((bin + 0.5) / NB), weight: 4, opacity: 0.95, interactive: false }).addTo(trackGroup);
        run = [trackLL[k - 1]];
      }
      bin = b;
      run.push(trackLL[k]);
    }
    if (run.length > 1) L.polyline(run, { color: trackRamp((bin + 0.5) / NB), weight: 4, opacity: 0.95, interactive: false }).addTo(trackGroup);
    var lab = document.getElementById("gp-track-lab");
    if (lab) lab.innerHTML = "<span>" + fmt(rg[0], 1) + " " + MODES[trackMode][1] + "</span><span>" + fmt(rg[1], 1) + " " + MODES[trackMode][1] + "</span>";
  }
  if (T && T.t.length) {
    for (var q = 0; q < T.t.length; q++) trackLL.push(L.latLng(T.lat[q] / 1e6, T.lon[q] / 1e6));
    trackRange.gs = rangeOf(T.gs);
    trackRange.p = rangeOf(T.p);
    counts.track = trackLL.length;
    drawTrack();
    addLayer("flown track (playback)", trackGroup, null,
             '<div style="margin-left:24px">colour: <select id="gp-track-mode"><option value="gs">ground speed</option><option value="p">power</option></select></div>' +
             '<div class="gp-bar" style="background:' + gradient(trackRamp) + '"></div><div class="gp-barlab" id="gp-track-lab"></div>');
    bounds.extend(L.latLngBounds(trackLL));
  }

  // mission items (home = 0, first item = 1)
  var itemMarkers = {}, itemGroup = L.featureGroup();
  function itemPopup(it) {
    var s = "<b>" + it.n + " " + esc(it.cmd) + "</b> (MAV_CMD " + it.id + ")";
    if (it.z !== null) s += "<br>altitude " + fmt(it.z, 1) + " m " + esc(it.frame) +
                            (it.alt !== null && it.frame !== "AMSL" ? " (" + fmt(it.alt, 1) + " m AMSL)" : "");
    s += "<br>param1-4: " + it.p.map(function (x) { return x === null ? "NaN" : x; }).join(", ");
    if (it.pos) s += "<br>" + fmt(it.ll[0], 7) + ", " + fmt(it.ll[1], 7);
    if (it.t !== null) s += "<br>done at t = " + fmt(it.t, 1) + " s, " + kj(it.e) + " used, SoC " + fmt(100 * it.soc, 1) + " %";
    return s;
  }
  var home = L.circleMarker(D.home.ll, { radius: 8, color: "#000", weight: 2, fillColor: "#1565c0", fillOpacity: 1, className: "gp-item gp-item-0" })
    .bindPopup("<b>0 home</b><br>" + fmt(D.home.ll[0], 7) + ", " + fmt(D.home.ll[1], 7) + "<br>" + fmt(D.home.alt, 1) + " m AMSL")
    .bindTooltip("0 home");
  itemGroup.addLayer(home);
  bounds.extend(D.home.ll);
  D.items.forEach(function (it) {
    if (!it.pos) return;
    var m = L.circleMarker(it.ll, { radius: 6, color: "#222", weight: 1.5, fillColor: "#fff", fillOpacity: 1,
                                    className: "gp-item gp-item-" + it.n })
      .bindPopup(itemPopup(it)).bindTooltip(it.n + " " + esc(it.cmd));
    itemMarkers[it.n] = m;
    itemGroup.addLayer(m);
    bounds.extend(it.ll);
  });
  addLayer("mission items (" + D.items.length + "), click for details", itemGroup, "border-radius:50%;background:#fff;border-color:#222;width:12px");
  if (D.rally && D.rally.length) {
    var rg = L.featureGroup();
    D.rally.forEach(function (p) {
      L.circleMarker(p.ll, { radius: 7, color: "#6a1b9a", weight: 2, fillColor: "#ce93d8", fillOpacity: 1, className: "gp-rally" })
        .bindPopup("<b>rally point R" + p.n + "</b><br>" + fmt(p.alt, 1) + " m AMSL").addTo(rg);
      bounds.extend(p.ll);
    });
    addLayer("rally points (" + D.rally.length + ")", rg, "border-radius:50%;background:#ce93d8;border-color:#6a1b9a;width:12px");
  }
  var V = D.verdict;
  if (V && V.pnr) {
    var pnr = L.circleMarker(V.pnr.ll, { radius: 10, color: "#b71c1c", weight: 3, fillColor: "#ffcdd2", fillOpacity: 0.9, className: "gp-pnr" })
      .bindPopup("<b>point of no return</b><br>t = " + fmt(V.pnr.t_s, 1) + " s" +
                 (V.pnr.at_dropoff ? " (at the drop-off)" : (V.pnr.n !== null ? " (item " + V.pnr.n + ")" : "")) +
                 "<br>return from there needs " + kj(V.pnr.return_energy_j));
    addLayer("point of no return", pnr, "border-radius:50%;background:#ffcdd2;border:3px solid #b71c1c;width:10px;height:10px");
  }
  if (V && V.violations && V.violations.length) {
    var vg = L.featureGroup();
    V.violations.forEach(function (v) {
      L.circleMarker(v.ll, { radius: 7, color: "#d50000", weight: 3, fill: false })
        .bindPopup("<b>" + esc(v.kind) + "</b>" + (v.building ? " building " + esc(v.building) : "") +
                   (v.n !== null ? "<br>item " + v.n : "") + "<br>t = " + fmt(v.t_s, 1) + " s, worst " + fmt(v.worst_m, 2) + " m")
        .addTo(vg);
    });
    addLayer("violations (" + V.violations.length + ")", vg, "border-radius:50%;border:3px solid #d50000;width:10px;height:10px");
  }
  var cursor = L.circleMarker([0, 0], { radius: 7, color: "#000", weight: 2, fillColor: "#ffeb3b", fillOpacity: 1, interactive: false });

  if (bounds.isValid()) map.fitBounds(bounds.pad(0.05), { animate: false });
  else map.setView(D.home.ll, 16, { animate: false });

  // ------------------------------------------------------------------ legend
  var legend = document.getElementById("gp-legend");
  legend.appendChild(el("h2", {}, "Layers"));
  layers.forEach(function (l, k) {
    var row = el("label", { "class": "gp-layer" });
    var cb = el("input", { type: "checkbox", id: "gp-layer-" + k });
    cb.checked = l.on;
    cb.addEventListener("change", function () { if (cb.checked) l.layer.addTo(map); else map.removeLayer(l.layer); });
    row.appendChild(cb);
    if (l.swatch !== null && l.swatch !== undefined) row.appendChild(el("span", { "class": "gp-sw", style: l.swatch }));
    row.appendChild(el("span", {}, l.name));
    legend.appendChild(row);
    if (l.extra) { var x = el("div"); x.innerHTML = l.extra; legend.appendChild(x); }
  });
  var bm = el("label", { "class": "gp-layer" });
  var bmcb = el("input", { type: "checkbox", id: "gp-basemap" });
  bmcb.addEventListener("change", function () { if (bmcb.checked) basemap.addTo(map).bringToBack(); else map.removeLayer(basemap); });
  bm.appendChild(bmcb);
  bm.appendChild(el("span", {}, "OpenStreetMap basemap (loads tiles from the internet)"));
  legend.appendChild(bm);
  var modeSel = document.getElementById("gp-track-mode");
  if (modeSel) modeSel.addEventListener("change", function () { trackMode = modeSel.value; drawTrack(); });
  if (T && T.t.length) drawTrack();

  // ------------------------------------------------------------------ verdict
  var vbox = document.getElementById("gp-verdict");
  if (V) {
    var cls = V.verdict === "GO" ? "gp-go" : (V.verdict === "NO-GO" ? "gp-nogo" : "gp-unknown");
    var s = '<span class="gp-badge ' + cls + '" id="gp-verdict-badge">' + esc(V.verdict || "no verdict") + "</span>";
    s += "energy " + kj(V.energy_j) + " of budget " + kj(V.budget_j) + " (reserve margin " + kj(V.reserve_margin_j) +
         (V.capacity_wh !== null ? ", battery " + fmt(V.capacity_wh, 1) + " Wh, reserve " + kj(V.reserve_j) : "") +
         "), " + fmt(V.duration_s, 1) + " s, SoC at the end " + fmt(100 * V.soc_end, 1) + " %";
    for (var ck in V.confidence || {}) s += "<br>" + esc(label(ck)) + ": " + esc(figure(ck, V.confidence[ck]));
    if (D.planner && D.planner.energy_j !== null)
      s += "<br>planner (" + esc(D.planner.name) + ") predicted " + kj(D.planner.energy_j) + ", " + fmt(D.planner.duration_s, 1) + " s" +
           (D.planner.flight_height_m !== null ? " at " + fmt(D.planner.flight_height_m, 1) + " m" : "");
    s += ' <span class="gp-note">(verdict from the ' + esc(V.source) + ")</span>";
    if (V.pnr) s += "<br>point of no return at t = " + fmt(V.pnr.t_s, 1) + " s" +
                   (V.pnr.at_dropoff ? " (the drop-off)" : (V.pnr.n !== null ? " (item " + V.pnr.n + ")" : "")) +
                   ": the return from there needs " + kj(V.pnr.return_energy_j);
    if (V.reasons.length) {
      var li = V.reasons.map(function (r) { return "<li>" + esc(r) + "</li>"; });
      s += '<ul id="gp-reasons">' + li.slice(0, 3).join("") + "</ul>";
      if (li.length > 3) s += "<details><summary>" + (li.length - 3) + " more reasons</summary><ul>" + li.slice(3).join("") + "</ul></details>";
    }
    if (V.warnings.length) s += "<ul>" + V.warnings.map(function (r) { return "<li>warning: " + esc(r) + "</li>"; }).join("") + "</ul>";
    vbox.innerHTML = s;
  } else {
    vbox.innerHTML = '<span class="gp-badge gp-unknown" id="gp-verdict-badge">no verdict</span>' +
      (D.buildings ? "the mission was not checked (plan --no-check), so it was not flown: no verdict, track or charts"
                   : "no scenario was given, so the mission was not flown (give --mission or --order for the verdict, track and charts)");
  }

  // ------------------------------------------------------------------ charts
  var charts = [];
  function lowerBound(a, x) {
    var lo = 0, hi = a.length - 1;
    while (lo < hi) { var mid = (lo + hi) >> 1; if (a[mid] < x) lo = mid + 1; else hi = mid; }
    if (lo > 0 && Math.abs(a[lo - 1] - x) < Math.abs(a[lo] - x)) lo--;
    return lo;
  }
  function niceTicks(lo, hi, n) {
    var span = hi - lo || 1, step = Math.pow(10, Math.floor(Math.log10(span / n)));
    var err = span / n / step;
    step *= err >= 7.5 ? 10 : err >= 3.5 ? 5 : err >= 1.5 ? 2 : 1;
    var out = [];
    for (var v = Math.ceil(lo / step) * step; v <= hi + 1e-9; v += step) out.push(Math.abs(v) < 1e-9 ? 0 : v);
    return out;
  }
  function chart(title, unit, series, hlines) {
    var W = Math.max(500, document.getElementById("gp-charts").clientWidth - 4), H = 150, ml = 56, mr = 150, mt = 16, mb = 22;
    var t = T.t, t0 = t[0], t1 = t[t.length - 1] > t0 ? t[t.length - 1] : t0 + 1;
    var lo = Infinity, hi = -Infinity;
    series.forEach(function (s) { var r = rangeOf(s.v); lo = Math.min(lo, r[0]); hi = Math.max(hi, r[1]); });
    (hlines || []).forEach(function (h) { if (h.y !== null) { lo = Math.min(lo, h.y); hi = Math.max(hi, h.y); } });
    if (!(hi > lo)) hi = lo + 1;
    var pad = 0.05 * (hi - lo); lo -= pad; hi += pad;
    var X = function (x) { return ml + (W - ml - mr) * (x - t0) / (t1 - t0); };
    var Y = function (y) { return mt + (H - mt - mb) * (1 - (y - lo) / (hi - lo)); };
    var g = svg("svg", { width: W, height: H, "class": "gp-chart", id: "gp-chart-" + charts.length });
    niceTicks(lo, hi, 4).forEach(function (v) {
      g.appendChild(svg("line", { x1: ml, x2: W - mr, y1: Y(v), y2: Y(v), "class": "gp-grid" }));
      var tx = svg("text", { x: ml - 4, y: Y(v) + 4, "text-anchor": "end" }); tx.textContent = String(+v.toFixed(6)); g.appendChild(tx);
    });
    niceTicks(t0, t1, 8).forEach(function (v) {
      var tx = svg("text", { x: X(v), y: H - 6, "text-anchor": "middle" }); tx.textContent = v + " s"; g.appendChild(tx);
    });
    var tt = svg("text", { x: ml, y: 12 }); tt.textContent = title + " (" + unit + ")"; g.appendChild(tt);
    (hlines || []).forEach(function (h) {
      if (h.y === null) return;
      g.appendChild(svg("line", { x1: ml, x2: W - mr, y1: Y(h.y), y2: Y(h.y), stroke: h.color, "stroke-dasharray": "4 3" }));
    });
    if (V && V.pnr && V.pnr.t_s !== null)
      g.appendChild(svg("line", { x1: X(V.pnr.t_s), x2: X(V.pnr.t_s), y1: mt, y2: H - mb, stroke: "#b71c1c", "stroke-dasharray": "6 3" }));
    series.forEach(function (s) {
      var d = [], pen = false;
      for (var i = 0; i < t.length; i++) {
        if (s.v[i] === null) { pen = false; continue; }
        d.push((pen ? "L" : "M") + X(t[i]).toFixed(1) + " " + Y(s.v[i]).toFixed(1));
        pen = true;
      }
      g.appendChild(svg("path", { d: d.join(""), fill: "none", stroke: s.color, "stroke-width": 1.5 }));
    });
    var legendItems = series.map(function (s) { return [s.name, s.color, ""]; })
      .concat((hlines || []).filter(function (h) { return h.y !== null; }).map(function (h) { return [h.label, h.color, "4 3"]; }));
    if (V && V.pnr) legendItems.push(["point of no return", "#b71c1c", "6 3"]);
    legendItems.forEach(function (li, k) {
      var y = mt + 8 + 14 * k, x = W - mr + 8;
      g.appendChild(svg("line", { x1: x, x2: x + 18, y1: y, y2: y, stroke: li[1], "stroke-width": 2, "stroke-dasharray": li[2] }));
      var lt = svg("text", { x: x + 22, y: y + 4 }); lt.textContent = li[0]; g.appendChild(lt);
    });
    var cur = svg("line", { x1: -10, x2: -10, y1: mt, y2: H - mb, stroke: "#000", "stroke-width": 1, visibility: "hidden" });
    g.appendChild(cur);
    var hit = svg("rect", { x: ml, y: mt, width: W - ml - mr, height: H - mt - mb, fill: "transparent" });
    g.appendChild(hit);
    hit.addEventListener("mousemove", function (ev) {
      var r = g.getBoundingClientRect();
      var tx = t0 + (ev.clientX - r.left - ml) / (W - ml - mr) * (t1 - t0);
      highlight(lowerBound(t, tx));
    });
    hit.addEventListener("mouseleave", function () { highlight(-1); });
    document.getElementById("gp-charts").appendChild(g);
    charts.push({ cursor: cur, X: X });
  }
  var chartBox = document.getElementById("gp-charts");
  if (T && T.t.length > 1) {
    chartBox.appendChild(el("h2", {}, "Playback over time"));
    chartBox.appendChild(el("p", { "class": "gp-note" },
      "Point-mass playback of the mission items, " + T.samples + " samples every " + T.dt_s + " s" +
      (T.stride > 1 ? " (one in " + T.stride + " drawn)" : "") + ". Hover to find the place on the map."));
    if (T.ground) {   // a DEM: the terrain profile under the track, both above the origin's ground
      chart("height and terrain profile (above the origin's ground)", "m",
            [{ name: "height", v: T.z, color: "#1565c0" }, { name: "terrain", v: T.ground, color: "#8d6e63" }],
            [{ y: T.ceiling_m, label: "ceiling", color: "#c62828" }]);
    } else {
      chart("height above ground", "m", [{ name: "height", v: T.z, color: "#1565c0" }],
            [{ y: T.ceiling_m, label: "ceiling", color: "#c62828" }]);
    }
    chart("speed", "m/s", [{ name: "ground speed", v: T.gs, color: "#1565c0" }, { name: "airspeed", v: T["as"], color: "#ef6c00" },
                          { name: "vertical", v: T.vz, color: "#2e7d32" }], []);
    chart("battery power", "W", [{ name: "power", v: T.p, color: "#6a1b9a" }], []);
    chart("state of charge", "%", [{ name: "state of charge", v: T.soc.map(function (x) { return 100 * x; }), color: "#1565c0" }],
          [{ y: 100 * T.floor_soc, label: "reserve floor " + fmt(100 * T.floor_soc, 0) + " %", color: "#c62828" }]);
  } else {
    chartBox.appendChild(el("p", { "class": "gp-note" }, "No playback: the mission was not flown" +
      (D.buildings ? " (not checked)." : " (no scenario was given).")));
  }

  var readout = document.getElementById("gp-readout");
  function highlight(k) {
    if (!T || k < 0 || k >= T.t.length) {
      if (map.hasLayer(cursor)) map.removeLayer(cursor);
      charts.forEach(function (c) { c.cursor.setAttribute("visibility", "hidden"); });
      return;
    }
    cursor.setLatLng(trackLL[k]);
    if (!map.hasLayer(cursor)) cursor.addTo(map);
    charts.forEach(function (c) {
      var x = c.X(T.t[k]);
      c.cursor.setAttribute("x1", x); c.cursor.setAttribute("x2", x); c.cursor.setAttribute("visibility", "visible");
    });
    readout.innerHTML = "<b>t = " + fmt(T.t[k], 1) + " s</b>, item " + T.seq[k] + "<br>height " + fmt(T.z[k], 1) +
      " m<br>ground speed " + fmt(T.gs[k], 1) + " m/s, airspeed " + fmt(T["as"][k], 1) + " m/s<br>power " + fmt(T.p[k], 0) +
      " W, SoC " + fmt(100 * T.soc[k], 1) + " %";
    readout.setAttribute("data-k", k);
  }
  // for scripts and tests driving the page: the Leaflet map and the track highlighter
  window.groundplanner = { map: map, highlight: highlight, trackLatLngs: trackLL };
  if (T && T.t.length) {
    map.on("mousemove", function (ev) {
      var p = ev.containerPoint, best = -1, bd = 144;  // within 12 px
      for (var k = 0; k < trackLL.length; k++) {
        var c = map.latLngToContainerPoint(trackLL[k]), dx = c.x - p.x, dy = c.y - p.y, d = dx * dx + dy * dy;
        if (d < bd) { bd = d; best = k; }
      }
      highlight(best);
    });
  }

  // ------------------------------------------------------------------ item table
  var tbl = document.getElementById("gp-items");
  var hdr = el("tr");
  ["#", "command", "frame", "altitude (m)", "param1", "param2", "param3", "param4", "done at (s)", "SoC (%)"].forEach(function (h, k) {
    hdr.appendChild(el("th", k === 1 ? { "class": "gp-cmd" } : {}, h));
  });
  tbl.appendChild(hdr);
  var homeRow = el("tr", { "class": "gp-row", "data-n": 0 });
  [0, "home", "AMSL", fmt(D.home.alt, 1), "", "", "", "", "", ""].forEach(function (v, k) { homeRow.appendChild(el("td", k === 1 ? { "class": "gp-cmd" } : {}, v)); });
  homeRow.addEventListener("click", function () { home.openPopup(); });
  tbl.appendChild(homeRow);
  var lastSel = null;
  D.items.forEach(function (it) {
    var tr = el("tr", { "class": "gp-row", "data-n": it.n, id: "gp-row-" + it.n });
    [it.n, it.cmd, it.frame, it.z === null ? "" : fmt(it.z, 1), it.p[0], it.p[1], it.p[2], it.p[3],
     it.t === null ? "" : fmt(it.t, 1), it.soc === null ? "" : fmt(100 * it.soc, 1)].forEach(function (v, k) {
      tr.appendChild(el("td", k === 1 ? { "class": "gp-cmd" } : {}, v === null ? "NaN" : v));
    });
    tr.addEventListener("click", function () {
      if (lastSel) lastSel.classList.remove("gp-sel");
      tr.classList.add("gp-sel"); lastSel = tr;
      var m = itemMarkers[it.n];
      if (m) m.openPopup();
      else L.popup().setLatLng(it.ll).setContent(itemPopup(it) + "<br>(no position of its own: shown where the vehicle is)").openOn(map);
      document.getElementById("map").scrollIntoView({ block: "nearest" });
    });
    tbl.appendChild(tr);
    counts.items++;
  });

  // ------------------------------------------------------------------ credits
  var cr = "Drawn by " + esc(D.generator) + " with Leaflet 1.9.4 (BSD-2-Clause, bundled). ";
  if (D.scenario) {
    cr += "Scenario " + esc(D.scenario.name) + (D.scenario.order ? ", order " + esc(D.scenario.order) : "") +
          (D.scenario.vehicle ? ", vehicle " + esc(D.scenario.vehicle) : "") + ". ";
    if (D.scenario.description) cr += esc(D.scenario.description) + " ";
    if (D.scenario.source) cr += "Buildings and order from " + esc(D.scenario.source) + ". ";
    if (D.scenario.note) cr += esc(D.scenario.note) + ". ";
  }
  cr += "No basemap is loaded until you switch it on; its tiles and attribution are OpenStreetMap's.";
  document.getElementById("gp-credits").innerHTML = cr;

  document.body.setAttribute("data-buildings", counts.buildings);
  document.body.setAttribute("data-items", counts.items);
  document.body.setAttribute("data-track-points", counts.track);
  document.body.setAttribute("data-ready", "1");
})();
