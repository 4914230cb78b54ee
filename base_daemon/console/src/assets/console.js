// The Outrider console page: the fixed map once (/api/map), then every
// snapshot from the live stream (/api/events, EventSource, which reconnects
// by itself), drawn into SVG and tables. The element ids and data attributes
// are listed in the base_console crate documentation: tests read them.
(function () {
  'use strict';
  const token = new URLSearchParams(location.search).get('token');
  const query = token ? '?token=' + encodeURIComponent(token) : '';
  const SVG = 'http://www.w3.org/2000/svg';
  const COLORS = ['#5aa2f0', '#f08a5a', '#b57cf0', '#4fd1c5', '#f0d35a', '#f05aa8'];
  const LOG_MAX = 500;
  const $ = (id) => document.getElementById(id);

  let map = null;        // MissionMap
  let geo = null;        // ENU -> SVG
  let svg = null;
  const robots = {};     // name -> {g, track, route, color}
  const edges = [];      // id -> {g, title, label}
  let maxSeq = 0;
  let sensedKey = '';

  function el(tag, attrs, parent) {
    const e = document.createElementNS(SVG, tag);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }
  function text(node, s) { if (node.textContent !== s) node.textContent = s; }
  function attr(node, k, v) { v = String(v); if (node.getAttribute(k) !== v) node.setAttribute(k, v); }
  function fmtS(s) { return s == null ? '–' : s.toFixed(1) + ' s'; }
  function fmtMs(ms) { return ms == null ? '–' : (ms < 10 ? ms.toFixed(2) : ms.toFixed(0)) + ' ms'; }
  function clock(ms) {
    if (ms == null) return '–';
    const s = Math.max(0, Math.floor(ms / 1000));
    const h = Math.floor(s / 3600), m = Math.floor(s / 60) % 60, r = s % 60;
    return (h ? h + ':' + String(m).padStart(2, '0') : String(m)) + ':' + String(r).padStart(2, '0');
  }
  // Mission time of a snapshot timestamp (the daemon's clock is on the Unix
  // scale, the simulator's starts at 0): relative to the team's start.
  let t0 = null;
  function missionTime(t) { return t0 == null ? clock(t) : clock(t - t0); }

  function setConn(state) { const c = $('conn'); attr(c, 'data-state', state); text(c, state); }

  function headers(json) {
    const h = {};
    if (json) h['Content-Type'] = 'application/json';
    if (token) h['Authorization'] = 'Bearer ' + token;
    return h;
  }

  // ---- the fixed map ---------------------------------------------------
  function drawMap() {
    const box = $('map');
    box.textContent = '';
    text($('mission'), map.mission);
    let minx = Infinity, miny = Infinity, maxx = -Infinity, maxy = -Infinity;
    const see = (p) => { minx = Math.min(minx, p[0]); maxx = Math.max(maxx, p[0]); miny = Math.min(miny, p[1]); maxy = Math.max(maxy, p[1]); };
    map.nodes.forEach((n) => see(n.enu));
    map.edges.forEach((e) => e.polyline.forEach(see));
    if (!isFinite(minx)) { minx = miny = 0; maxx = maxy = 100; }
    const span = Math.max(maxx - minx, maxy - miny, 10);
    const pad = span * 0.06;
    const w = maxx - minx + 2 * pad, h = maxy - miny + 2 * pad;
    const unit = span / 100;
    geo = { unit, x: (x) => x - minx + pad, y: (y) => maxy - y + pad };
    svg = el('svg', { viewBox: `0 0 ${w} ${h}`, preserveAspectRatio: 'xMidYMid meet', 'font-size': 2.4 * unit });
    box.appendChild(svg);
    const layers = {};
    ['edges', 'labels', 'routes', 'tracks', 'nodes', 'robots', 'legend'].forEach((k) => { layers[k] = el('g', { class: k }, svg); });
    svg.layers = layers;
    const pts = (line) => line.map((p) => geo.x(p[0]).toFixed(2) + ',' + geo.y(p[1]).toFixed(2)).join(' ');

    map.edges.forEach((e) => {
      const g = el('g', { class: 'edge', 'data-edge': e.id, 'data-name': e.name, 'data-state': 'unknown', 'data-source': 'prior', 'data-p-blocked': e.p_blocked }, layers.edges);
      el('polyline', { points: pts(e.polyline), 'stroke-width': 3, 'vector-effect': 'non-scaling-stroke' }, g);
      el('polyline', { class: 'hit', points: pts(e.polyline), 'stroke-width': 12, 'vector-effect': 'non-scaling-stroke' }, g);
      const title = el('title', {}, g);
      let label = null;
      if (e.p_blocked > 0) {
        const mid = midpoint(e.polyline);
        label = el('text', { class: 'p-blocked', 'data-edge': e.id, x: geo.x(mid[0]), y: geo.y(mid[1]) - unit, 'text-anchor': 'middle', 'stroke-width': unit * 0.5 }, layers.labels);
        label.textContent = 'p=' + e.p_blocked.toFixed(2);
      }
      edges[e.id] = { g, title, label, edge: e };
    });
    const goals = new Set(map.robots.map((r) => r.goal));
    map.nodes.forEach((n, i) => {
      el('circle', { class: 'node' + (goals.has(i) ? ' goal' : ''), 'data-node': n.name, cx: geo.x(n.enu[0]), cy: geo.y(n.enu[1]), r: unit * 0.9, 'stroke-width': unit * 0.4 }, layers.nodes);
      const t = el('text', { class: 'node-name', x: geo.x(n.enu[0]) + unit * 1.4, y: geo.y(n.enu[1]) - unit * 1.2, 'stroke-width': unit * 0.5 }, layers.nodes);
      t.textContent = n.name;
    });
    map.robots.forEach((r, i) => {
      const color = COLORS[i % COLORS.length];
      const track = el('polyline', { class: 'track', 'data-robot': r.name, stroke: color, 'stroke-width': 2, 'vector-effect': 'non-scaling-stroke', points: '' }, layers.tracks);
      const route = el('polyline', { class: 'route', 'data-robot': r.name, 'data-command': '', stroke: color, 'stroke-width': 10, 'vector-effect': 'non-scaling-stroke', points: '' }, layers.routes);
      const g = el('g', { class: 'robot', 'data-name': r.name, 'data-x': '', 'data-y': '', 'data-heading': '', 'data-phase': '' }, layers.robots);
      const s = unit * 2.2;
      // The arrow turns with the heading; the name stays upright.
      const arrow = el('g', { class: 'heading' }, g);
      el('polygon', { points: `${s},0 ${-s * 0.7},${s * 0.6} ${-s * 0.35},0 ${-s * 0.7},${-s * 0.6}`, fill: color, 'stroke-width': unit * 0.15 }, arrow);
      const name = el('text', { x: s * 0.9, y: -s * 0.9, 'stroke-width': unit * 0.5 }, g);
      name.textContent = r.name;
      const title = el('title', {}, g);
      title.textContent = r.name;
      robots[r.name] = { g, arrow, title, track, route, color };
    });
    legend(layers.legend, w, h, unit);
    teamRows();
    reportForm();
  }

  function midpoint(line) {
    if (line.length < 2) return line[0] || [0, 0];
    let total = 0;
    for (let i = 1; i < line.length; i++) total += Math.hypot(line[i][0] - line[i - 1][0], line[i][1] - line[i - 1][1]);
    let half = total / 2;
    for (let i = 1; i < line.length; i++) {
      const d = Math.hypot(line[i][0] - line[i - 1][0], line[i][1] - line[i - 1][1]);
      if (half <= d && d > 0) {
        const f = half / d;
        return [line[i - 1][0] + f * (line[i][0] - line[i - 1][0]), line[i - 1][1] + f * (line[i][1] - line[i - 1][1])];
      }
      half -= d;
    }
    return line[line.length - 1];
  }

  function legend(g, w, h, unit) {
    const items = [['unknown', 'var(--unknown)', '6 4'], ['open', 'var(--open)', ''], ['blocked', 'var(--blocked)', '']];
    items.forEach((it, i) => {
      const y = h - unit * (2 + 3 * (items.length - 1 - i));
      el('line', { x1: unit * 2, y1: y, x2: unit * 7, y2: y, stroke: it[1], 'stroke-width': 3, 'stroke-dasharray': it[2], 'vector-effect': 'non-scaling-stroke' }, g);
      el('text', { x: unit * 8, y: y + unit * 0.8 }, g).textContent = it[0];
    });
    // Scale bar: a round length near a fifth of the width.
    const target = w / 5, pow = Math.pow(10, Math.floor(Math.log10(target)));
    const len = [5, 2, 1].map((k) => k * pow).find((v) => v <= target) || pow;
    const x0 = w - unit * 3 - len, y0 = h - unit * 2;
    el('line', { x1: x0, y1: y0, x2: x0 + len, y2: y0, stroke: 'var(--text)', 'stroke-width': 2, 'vector-effect': 'non-scaling-stroke' }, g);
    el('text', { x: x0 + len / 2, y: y0 - unit, 'text-anchor': 'middle' }, g).textContent = len + ' m';
  }

  function teamRows() {
    const body = $('team').tBodies[0];
    body.textContent = '';
    map.robots.forEach((r) => {
      const tr = document.createElement('tr');
      tr.setAttribute('data-robot', r.name);
      ['name', 'phase', 'command', 'eta', 'link', 'rtt', 'loss', 'retx', 'ekf', 'heard'].forEach((c) => {
        const td = document.createElement('td');
        td.className = c;
        tr.appendChild(td);
      });
      const sw = document.createElement('span');
      sw.className = 'swatch';
      sw.style.background = robots[r.name].color;
      tr.cells[0].append(sw, r.name);
      body.appendChild(tr);
    });
  }

  function reportForm() {
    const sel = $('report-edge');
    sel.textContent = '';
    const sorted = map.edges.slice().sort((a, b) => (b.p_blocked > 0) - (a.p_blocked > 0) || a.id - b.id);
    sorted.forEach((e) => {
      const o = document.createElement('option');
      o.value = String(e.id);
      o.textContent = e.name + (e.p_blocked > 0 ? ' (p=' + e.p_blocked.toFixed(2) + ')' : '');
      sel.appendChild(o);
    });
  }

  // ---- each snapshot ---------------------------------------------------
  function render(s) {
    const team = s.team;
    if (team.elapsed_ms > 0 || t0 == null) t0 = s.t_ms - team.elapsed_ms;
    const st = $('status');
    attr(st, 'data-stopped', team.stopped ? 'true' : 'false');
    text(st, team.stopped ? 'STOPPED' : team.phase.toUpperCase());
    text($('clock'), clock(team.elapsed_ms));
    text($('fig-makespan'), fmtS(team.expected_makespan_s));
    text($('fig-remaining'), team.expected_remaining_ms == null ? '–' : clock(team.expected_remaining_ms));
    text($('fig-decision'), fmtMs(team.decision_ms));
    text($('fig-mean-decision'), fmtMs(team.mean_decision_ms));
    text($('fig-decisions'), String(team.decisions));
    text($('fig-epoch'), String(team.epoch));
    text($('fig-phase'), team.phase + (team.planning ? ' (planning)' : ''));
    s.edges.forEach((v, i) => renderEdge(i, v));
    const targets = new Set();
    s.robots.forEach((r) => { renderRobot(r); if (r.command && r.command.sense_edge != null) targets.add(r.command.sense_edge); });
    edges.forEach((e, i) => { if (e) e.g.classList.toggle('sense-target', targets.has(i)); });
    renderSensed(s.sensed);
    renderLog(s.log);
  }

  function renderEdge(i, v) {
    const e = edges[i];
    if (!e) return;
    attr(e.g, 'data-state', v.state);
    attr(e.g, 'data-source', v.source);
    let t = `${e.edge.name} (edge ${i}): ${v.state}, p_blocked ${e.edge.p_blocked.toFixed(2)}, ${e.edge.length_m.toFixed(0)} m`;
    if (v.source === 'robot') t += `; sensed by ${v.by} at ${missionTime(v.t_ms)}`;
    else if (v.source === 'operator') t += `; reported by the operator at ${missionTime(v.t_ms)}`;
    text(e.title, t);
    if (e.label) e.label.style.display = v.state === 'unknown' ? '' : 'none';
  }

  function nodeXY(n) { const p = map.nodes[n] && map.nodes[n].enu; return p ? [geo.x(p[0]), geo.y(p[1])] : null; }

  // The polyline of the edge between nodes a and b (the shortest if parallel), from a.
  function edgeLine(a, b) {
    let best = null;
    map.edges.forEach((e) => {
      if ((e.a === a && e.b === b) || (e.a === b && e.b === a)) {
        if (!best || e.length_m < best.length_m) best = e;
      }
    });
    if (!best) return null;
    const line = best.polyline.map((p) => [geo.x(p[0]), geo.y(p[1])]);
    return best.a === a ? line : line.reverse();
  }

  function renderRobot(r) {
    const v = robots[r.name];
    if (!v) return;
    const row = document.querySelector(`#team tr[data-robot="${CSS.escape(r.name)}"]`);
    attr(v.g, 'data-phase', r.phase);
    if (r.pose) {
      const x = geo.x(r.pose.x), y = geo.y(r.pose.y);
      attr(v.g, 'data-x', r.pose.x.toFixed(2));
      attr(v.g, 'data-y', r.pose.y.toFixed(2));
      attr(v.g, 'data-heading', r.pose.heading_rad.toFixed(3));
      // ENU heading is counter-clockwise from East; SVG's y points down.
      attr(v.g, 'transform', `translate(${x.toFixed(2)},${y.toFixed(2)})`);
      attr(v.arrow, 'transform', `rotate(${(-r.pose.heading_rad * 180 / Math.PI).toFixed(1)})`);
      v.title.textContent = `${r.name}: ${r.phase}, ${r.speed_mps.toFixed(1)} m/s at (${r.pose.x.toFixed(1)}, ${r.pose.y.toFixed(1)})`;
    }
    attr(v.track, 'points', r.track.map((p) => geo.x(p[0]).toFixed(1) + ',' + geo.y(p[1]).toFixed(1)).join(' '));
    const c = r.command;
    let route = '';
    if (c && c.route.length) {
      // From the robot to the node it drives to, then along the route's edges.
      const k = r.path_index;
      const pts = [];
      let first = 0;
      if (r.pose && k != null && k < c.route.length) {
        pts.push([geo.x(r.pose.x), geo.y(r.pose.y)]);
        first = k;
      }
      const start = nodeXY(c.route[first]);
      if (start) pts.push(start);
      for (let j = first + 1; j < c.route.length; j++) {
        const line = edgeLine(c.route[j - 1], c.route[j]);
        if (line) pts.push(...line.slice(1));
        else { const p = nodeXY(c.route[j]); if (p) pts.push(p); }
      }
      route = pts.map((p) => p[0].toFixed(1) + ',' + p[1].toFixed(1)).join(' ');
    }
    attr(v.route, 'points', route);
    attr(v.route, 'data-command', c ? c.id : '');
    if (!row) return;
    const cell = (k) => row.querySelector('td.' + k);
    text(cell('phase'), r.phase);
    let cmd = '–';
    if (c) {
      cmd = `#${c.id} ${c.kind}`;
      if (c.sense_edge != null && map.edges[c.sense_edge]) cmd += ' ' + map.edges[c.sense_edge].name;
      if (c.wait_s != null) cmd += ` ≤ ${c.wait_s.toFixed(0)} s`;
      if (c.route.length > 1) cmd += ' → ' + (map.nodes[c.route[c.route.length - 1]] || {}).name;
    } else if (r.finished) cmd = 'finished: ' + r.finished;
    text(cell('command'), cmd);
    text(cell('eta'), r.eta_s == null ? '–' : r.eta_s.toFixed(0) + ' s');
    const link = cell('link');
    attr(link, 'data-state', r.link.state);
    text(link, r.link.state);
    link.title = `session ${r.link.established ? 'established' : 'not established'}; coordinator: ${r.coordinator_link}; ${r.link.pending} pending, ${r.link.rejected} rejected`;
    text(cell('rtt'), r.link.state === 'none' ? '–' : r.link.srtt_ms + ' ms');
    text(cell('loss'), r.link.state === 'none' ? '–' : (r.link.loss_permille / 10).toFixed(1) + ' %');
    text(cell('retx'), r.link.state === 'none' ? '–' : String(r.link.retransmits));
    const ekf = cell('ekf');
    attr(ekf, 'data-state', r.health || '');
    text(ekf, r.health || '–');
    text(cell('heard'), r.link.heard_ago_ms == null ? '–' : (r.link.heard_ago_ms / 1000).toFixed(1) + ' s ago');
  }

  function renderSensed(list) {
    const key = list.length + ':' + (list.length ? list[list.length - 1].t_ms + list[list.length - 1].edge_name : '');
    if (key === sensedKey) return;
    sensedKey = key;
    const ol = $('sensed');
    ol.textContent = '';
    for (let i = list.length - 1; i >= 0; i--) {
      const r = list[i];
      const li = document.createElement('li');
      li.setAttribute('data-edge', r.edge);
      li.setAttribute('data-robot', r.robot);
      li.setAttribute('data-traversable', r.traversable ? 'true' : 'false');
      const t = document.createElement('span');
      t.className = 't';
      t.textContent = missionTime(r.t_ms);
      const what = document.createElement('span');
      what.className = 'what';
      what.textContent = `${r.robot}: ${r.edge_name} ${r.traversable ? 'open' : 'BLOCKED'}`;
      li.append(t, what);
      ol.appendChild(li);
    }
  }

  function renderLog(entries) {
    const ol = $('log');
    if (entries.length && entries[entries.length - 1].seq < maxSeq) {
      // A new run (the daemon restarted): its numbering starts again.
      ol.textContent = '';
      maxSeq = 0;
    }
    entries.forEach((e) => {
      if (e.seq <= maxSeq) return;
      maxSeq = e.seq;
      const li = document.createElement('li');
      li.setAttribute('data-seq', e.seq);
      li.setAttribute('data-level', e.level);
      const t = document.createElement('span');
      t.className = 't';
      t.textContent = missionTime(e.t_ms);
      li.append(t, e.text);
      ol.insertBefore(li, ol.firstChild);
    });
    while (ol.children.length > LOG_MAX) ol.removeChild(ol.lastChild);
  }

  // ---- commands --------------------------------------------------------
  async function send(body) {
    const out = $('cmd-result');
    attr(out, 'data-ok', '');
    text(out, body.command + '…');
    try {
      const r = await fetch('/api/command', { method: 'POST', headers: headers(true), body: JSON.stringify(body) });
      const answer = await r.json().catch(() => ({ error: 'HTTP ' + r.status }));
      attr(out, 'data-ok', r.ok ? 'true' : 'false');
      text(out, r.ok ? body.command + ': ok' : body.command + ': ' + (answer.error || 'HTTP ' + r.status));
    } catch (e) {
      attr(out, 'data-ok', 'false');
      text(out, body.command + ': the console cannot be reached (' + e.message + ')');
    }
  }
  $('btn-stop').addEventListener('click', () => send({ command: 'stop' }));
  $('btn-resume').addEventListener('click', () => send({ command: 'resume' }));
  $('btn-abort').addEventListener('click', () => {
    if (window.confirm('Abort the mission? Every robot stops and the mission ends.')) send({ command: 'abort' });
  });
  $('report').addEventListener('submit', (ev) => {
    ev.preventDefault();
    const edge = Number($('report-edge').value);
    if (!Number.isInteger(edge)) return;
    send({ command: 'report', edge, state: $('report-state').value });
  });

  // ---- connection ------------------------------------------------------
  let source = null;
  function connect() {
    if (source) source.close();
    setConn(source ? 'reconnecting' : 'connecting');
    source = new EventSource('/api/events' + query);
    source.addEventListener('state', (ev) => {
      setConn('live');
      try { render(JSON.parse(ev.data)); } catch (e) { console.error(e); }
    });
    source.onopen = () => setConn('live');
    source.onerror = () => {
      if (source.readyState === EventSource.CLOSED) {
        // Refused (HTTP error) or gone: EventSource gives up; try again later.
        probe();
        setTimeout(connect, 5000);
      } else {
        setConn('reconnecting');
      }
    };
  }
  async function probe() {
    try {
      const r = await fetch('/api/state' + query, { headers: headers(false) });
      setConn(r.status === 401 || r.status === 403 ? 'refused' : 'reconnecting');
    } catch (e) { setConn('reconnecting'); }
  }

  async function start() {
    for (;;) {
      try {
        const r = await fetch('/api/map' + query, { headers: headers(false) });
        if (r.status === 401 || r.status === 403) {
          setConn('refused');
          const e = await r.json().catch(() => ({}));
          $('map').firstChild.textContent = 'refused: ' + (e.error || r.status) + ' — add ?token=TOKEN to the address of this page';
        } else if (r.ok) {
          map = await r.json();
          drawMap();
          connect();
          return;
        }
      } catch (e) { setConn('reconnecting'); }
      await new Promise((res) => setTimeout(res, 3000));
    }
  }
  start();
})();
