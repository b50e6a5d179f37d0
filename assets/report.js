// The report's explorer, over the data the page embeds (#hfsweep-data and
// the trials' curves, #hfsweep-curves):
// parallel coordinates of the cells whose axes brush, the learning curves of
// the cells selected (and of one cell's trials), and a sortable, filtered,
// paginated cell table. One selection drives all three. No libraries, no
// network. For headless checks the body gets, once rendered,
// data-render-ms, data-selected-cells, data-selected-trials, data-axes (each
// axis's ticks, and how many cells it would draw outside itself) and
// data-curves-range (the curves' error axis); `#brush=key:lo:hi;key:lo:hi`
// in the URL brushes on load, and `&pick=N` (or `#pick=N`) picks cell N.
(() => {
  'use strict';
  const D = JSON.parse(document.getElementById('hfsweep-data').textContent);
  const cells = D.cells;
  // Each trial's curve, its points in turn; NaN where it has none.
  const values = JSON.parse(document.getElementById('hfsweep-curves').textContent);
  const curve = Float32Array.from(values, v => (v === null ? NaN : v * D.curves.unit));
  const steps = D.curves.steps;
  const P = steps.length;
  const PAGE = 25;
  const $ = id => document.getElementById(id);
  const escape = s => String(s).replace(/&/g, '&amp;').replace(/</g, '&lt;').replace(/>/g, '&gt;');
  const shown = v => (typeof v === 'number' ? String(+v.toPrecision(4)) : escape(v));
  const fixed = (x, d) => (x === null || x === undefined ? '—' : x.toFixed(d));

  // The axes: each swept key, then the cell's mean final error. A value's
  // position runs from 0 (bottom) to 1 (top) over every cell's values, the
  // control's too; null where it has none (a missing mean). A log axis whose
  // cells include 0 (the control's P(feedback)) keeps its bottom for it; an
  // axis of one value draws it in its middle.
  const ZERO = 0.1;
  const axes = D.keys.map((k, i) => ({ ...k, of: c => c.v[i] }));
  axes.push({ name: 'final error (rad)', numeric: true, log: false, of: c => c.mean });
  for (const a of axes) {
    const values = cells.map(a.of).filter(v => v !== null && v !== undefined);
    if (a.numeric) {
      a.t = a.log ? Math.log10 : x => x;
      a.zero = a.log && values.some(v => v <= 0);
      let lo = Infinity, hi = -Infinity;
      for (const v of values) {
        if (a.log && v <= 0) continue;
        const x = a.t(v);
        if (x < lo) lo = x;
        if (x > hi) hi = x;
      }
      if (!isFinite(lo)) [lo, hi] = [0, 0];
      [a.lo, a.hi, a.single] = [lo, hi, !(hi > lo)];
    } else {
      a.levels = [...new Set(values)].sort();
    }
    a.ticks = ticks(a);
  }
  function position(a, v) {
    if (v === null || v === undefined) return null;
    if (!a.numeric) {
      const i = a.levels.indexOf(v);
      return i < 0 ? null : a.levels.length > 1 ? i / (a.levels.length - 1) : 0.5;
    }
    if (a.log && v <= 0) return 0;
    const p = a.single ? 0.5 : (a.t(v) - a.lo) / (a.hi - a.lo);
    return a.zero ? ZERO + (1 - ZERO) * p : p;
  }
  // Each tick's position and label: a text axis's levels, a numeric one's
  // quarters (its one value, where it has one), and 0 at a log axis's bottom.
  function ticks(a) {
    const label = x => String(+(a.log ? Math.pow(10, x) : x).toPrecision(3));
    if (!a.numeric) return a.levels.map((l, k) => [a.levels.length > 1 ? k / (a.levels.length - 1) : 0.5, l]);
    const inner = a.single ? [0.5] : [0, 0.25, 0.5, 0.75, 1];
    const out = inner.map(q => [a.zero ? ZERO + (1 - ZERO) * q : q, label(a.single ? a.lo : a.lo + q * (a.hi - a.lo))]);
    return a.zero ? [[0, '0'], ...out] : out;
  }
  cells.forEach((c, i) => {
    c.index = i;
    c.pos = axes.map(a => position(a, a.of(c)));
    c.text = [c.group, ...c.v].join(' ').toLowerCase();
  });

  // The selection: every brush (an axis → [lo, hi] in positions) and the
  // text filter.
  const brushes = new Map();
  let filter = '';
  let picked = null;
  let sort = { col: null, dir: 1 };
  let page = 0;
  const pick = (location.hash.match(/(?:^#|&)pick=(\d+)/) || [])[1];
  if (pick !== undefined && +pick < cells.length) picked = +pick;
  const selected = c =>
    [...brushes].every(([i, [lo, hi]]) => c.pos[i] !== null && c.pos[i] >= lo && c.pos[i] <= hi) &&
    (!filter || c.text.includes(filter));

  // Viridis, in eight stops, for the final error.
  const VIRIDIS = ['#440154', '#46327e', '#365c8d', '#277f8e', '#1fa187', '#4ac16d', '#a0da39', '#fde725'];
  const colour = p => VIRIDIS[Math.max(0, Math.min(7, Math.floor(p * 8)))];

  function surface(canvas) {
    const ratio = window.devicePixelRatio || 1;
    const w = canvas.clientWidth || 1200, h = canvas.height / (canvas.dataset.ratio || 1);
    canvas.dataset.ratio = ratio;
    canvas.width = w * ratio;
    canvas.height = h * ratio;
    canvas.style.height = h + 'px';
    const g = canvas.getContext('2d');
    g.setTransform(ratio, 0, 0, ratio, 0, 0);
    g.font = '12px sans-serif';
    return { g, w, h };
  }

  // Parallel coordinates.
  const par = $('parallel');
  const M = { left: 70, right: 70, top: 34, bottom: 26 };
  let parSize = null;
  const axisX = i => M.left + (axes.length > 1 ? (i * (parSize.w - M.left - M.right)) / (axes.length - 1) : (parSize.w - M.left - M.right) / 2);
  const axisY = p => M.top + (1 - p) * (parSize.h - M.top - M.bottom);
  function drawParallel() {
    parSize = parSize || surface(par);
    const { g, w, h } = parSize;
    g.clearRect(0, 0, w, h);
    const errorAxis = axes.length - 1;
    const buckets = VIRIDIS.map(() => []);
    const faint = [];
    for (const c of cells) {
      if (c.pos.some(p => p === null)) continue;
      if (selected(c)) buckets[VIRIDIS.indexOf(colour(c.pos[errorAxis]))].push(c);
      else faint.push(c);
    }
    const lines = (list, style, width) => {
      if (!list.length) return;
      g.beginPath();
      for (const c of list) {
        c.pos.forEach((p, i) => (i ? g.lineTo(axisX(i), axisY(p)) : g.moveTo(axisX(i), axisY(p))));
      }
      g.strokeStyle = style;
      g.lineWidth = width;
      g.stroke();
    };
    // Fainter the more lines there are, so that thousands stay readable.
    const alpha = (n, most) => Math.max(0.015, Math.min(most, 40 / Math.max(1, n)));
    lines(faint, `rgba(0,0,0,${alpha(faint.length, 0.08)})`, 1);
    const chosen = buckets.reduce((n, l) => n + l.length, 0);
    const hex = Math.round(255 * alpha(chosen / 4, 0.7)).toString(16).padStart(2, '0');
    buckets.forEach((list, k) => lines(list, VIRIDIS[k] + hex, 1.2));
    axes.forEach((a, i) => {
      const x = axisX(i);
      g.strokeStyle = '#333';
      g.lineWidth = 1;
      g.beginPath();
      g.moveTo(x, axisY(0));
      g.lineTo(x, axisY(1));
      g.stroke();
      g.fillStyle = '#222';
      g.textAlign = 'center';
      g.fillText(a.name + (a.log ? ' (log)' : ''), x, 16);
      g.textAlign = 'right';
      for (const [p, label] of a.ticks) g.fillText(label, x - 5, axisY(p) + 4);
      const b = brushes.get(i);
      if (b) {
        g.fillStyle = 'rgba(255,140,0,0.35)';
        const [lo, hi] = [Math.max(0, b[0]), Math.min(1, b[1])];
        g.fillRect(x - 7, axisY(hi), 14, axisY(lo) - axisY(hi));
      }
    });
  }

  let drag = null;
  const toP = y => Math.max(0, Math.min(1, 1 - (y - M.top) / (parSize.h - M.top - M.bottom)));
  par.addEventListener('mousedown', e => {
    const r = par.getBoundingClientRect();
    const [x, y] = [e.clientX - r.left, e.clientY - r.top];
    const i = axes.findIndex((_, k) => Math.abs(axisX(k) - x) < 20);
    if (i >= 0) drag = { i, from: toP(y), moved: false };
  });
  window.addEventListener('mousemove', e => {
    if (!drag) return;
    const p = toP(e.clientY - par.getBoundingClientRect().top);
    if (Math.abs(p - drag.from) > 0.01) drag.moved = true;
    if (drag.moved) brushes.set(drag.i, [Math.min(p, drag.from), Math.max(p, drag.from)]);
    schedule();
  });
  window.addEventListener('mouseup', () => {
    if (drag && !drag.moved) brushes.delete(drag.i);
    if (drag) schedule();
    drag = null;
  });

  // Learning curves: mean ± SEM over trials, point by point.
  function pooled(list) {
    const sum = new Float64Array(P), sq = new Float64Array(P), n = new Uint32Array(P);
    for (const c of list) {
      for (let t = c.first; t < c.first + c.trials; t++) {
        for (let j = 0; j < P; j++) {
          const v = curve[t * P + j];
          if (!Number.isNaN(v)) {
            sum[j] += v;
            sq[j] += v * v;
            n[j]++;
          }
        }
      }
    }
    const out = [];
    for (let j = 0; j < P; j++) {
      if (!n[j]) continue;
      const mean = sum[j] / n[j];
      const sd = n[j] > 1 ? Math.sqrt(Math.max(0, (sq[j] - n[j] * mean * mean) / (n[j] - 1))) : 0;
      out.push([steps[j], mean, sd / Math.sqrt(n[j])]);
    }
    return out;
  }
  const curvesCanvas = $('curves');
  let curvesSize = null;
  function drawCurves(chosen) {
    curvesSize = curvesSize || surface(curvesCanvas);
    const { g, w, h } = curvesSize;
    g.clearRect(0, 0, w, h);
    const series = [];
    const feedback = chosen.filter(c => !c.control);
    if (feedback.length) series.push({ name: `selection: ${feedback.length} cells`, colour: '#4e79a7', points: pooled(feedback), band: true });
    const control = cells.filter(c => c.control);
    if (control.length) series.push({ name: 'control', colour: '#888888', points: pooled(control), band: true });
    if (picked !== null) {
      const c = cells[picked];
      for (let t = c.first; t < c.first + c.trials; t++) {
        const pts = [];
        for (let j = 0; j < P; j++) if (!Number.isNaN(curve[t * P + j])) pts.push([steps[j], curve[t * P + j], 0]);
        series.push({ name: null, colour: 'rgba(242,142,43,0.45)', points: pts, band: false, width: 1 });
      }
      series.push({ name: `cell ${cellName(c)}: its ${c.trials} trials`, colour: '#e15759', points: pooled([c]), band: true });
    }
    const L = { left: 60, right: 16, top: 12, bottom: 34 };
    // The error axis spans the means ± SEM; a single trial's curve (one
    // diverging, say) is clipped to it rather than stretching it.
    let lo = Infinity, hi = -Infinity, end = 1;
    for (const s of series) for (const [x, m, e] of s.points) {
      end = Math.max(end, x);
      if (!s.band) continue;
      lo = Math.min(lo, m - e);
      hi = Math.max(hi, m + e);
    }
    if (!isFinite(lo)) [lo, hi] = [0, 1];
    const pad = (hi - lo) * 0.05 || 0.01;
    [lo, hi] = [Math.max(0, lo - pad), hi + pad];
    document.body.dataset.curvesRange = `${lo.toFixed(4)} ${hi.toFixed(4)}`;
    const X = x => L.left + (x / end) * (w - L.left - L.right);
    const Y = y => L.top + (1 - (y - lo) / (hi - lo)) * (h - L.top - L.bottom);
    g.strokeStyle = '#333';
    g.lineWidth = 1;
    g.strokeRect(L.left, L.top, w - L.left - L.right, h - L.top - L.bottom);
    g.fillStyle = '#222';
    g.textAlign = 'right';
    for (let k = 0; k <= 4; k++) {
      const y = lo + ((hi - lo) * k) / 4;
      g.fillText(y.toFixed(3), L.left - 4, Y(y) + 4);
    }
    g.textAlign = 'center';
    for (let k = 0; k <= 5; k++) g.fillText(String(Math.round((end * k) / 5)), X((end * k) / 5), h - 18);
    g.fillText('step; tracking error per bin (rad), mean ± SEM', w / 2, h - 3);
    let legend = 0;
    g.save();
    g.beginPath();
    g.rect(L.left, L.top, w - L.left - L.right, h - L.top - L.bottom);
    g.clip();
    for (const s of series) {
      if (s.band && s.points.length) {
        g.fillStyle = s.colour + '30';
        g.beginPath();
        s.points.forEach(([x, m, e], k) => (k ? g.lineTo(X(x), Y(m + e)) : g.moveTo(X(x), Y(m + e))));
        for (let k = s.points.length - 1; k >= 0; k--) g.lineTo(X(s.points[k][0]), Y(s.points[k][1] - s.points[k][2]));
        g.fill();
      }
      g.strokeStyle = s.colour;
      g.lineWidth = s.width || 2;
      g.beginPath();
      s.points.forEach(([x, m], k) => (k ? g.lineTo(X(x), Y(m)) : g.moveTo(X(x), Y(m))));
      g.stroke();
      if (s.name) {
        g.fillStyle = s.colour;
        g.textAlign = 'left';
        g.fillText(s.name, L.left + 10, L.top + 16 + 16 * legend++);
      }
    }
    g.restore();
  }

  // The cell table.
  const cellName = c => D.keys.map((k, i) => `${k.name}=${shown(c.v[i])}`).join(' ') || c.group;
  const columns = [
    ['group', c => c.group],
    ...D.keys.map((k, i) => [k.name, c => c.v[i]]),
    ['n', c => c.n],
    ['diverged', c => c.diverged],
    ['mean', c => c.mean],
    ['± SEM', c => c.sem],
    ['vs control', c => c.diff],
    ['p (Holm)', c => c.p],
  ];
  function order(list) {
    if (sort.col === null) return list;
    const get = columns[sort.col][1];
    return [...list].sort((a, b) => {
      const [x, y] = [get(a), get(b)];
      if (x === null || x === undefined) return 1;
      if (y === null || y === undefined) return -1;
      return (x < y ? -1 : x > y ? 1 : 0) * sort.dir;
    });
  }
  function drawTable(chosen) {
    const rows = order(chosen);
    const pages = Math.max(1, Math.ceil(rows.length / PAGE));
    page = Math.min(page, pages - 1);
    const head = columns
      .map(([name], k) => `<th data-col="${k}">${escape(name)}${sort.col === k ? (sort.dir > 0 ? ' ▲' : ' ▼') : ''}</th>`)
      .join('');
    const body = rows.slice(page * PAGE, (page + 1) * PAGE).map(c => {
      const i = c.index;
      const star = c.p !== null && c.p < 0.05 ? ' ★' : '';
      return `<tr class="row${i === picked ? ' picked' : ''}" data-cell="${i}">` +
        `<td class="${c.control ? 'control' : ''}">${escape(c.group)}${c.control ? ' (control)' : ''}</td>` +
        c.v.map(v => `<td>${shown(v)}</td>`).join('') +
        `<td>${c.n}</td><td>${c.diverged}</td><td>${fixed(c.mean, 4)}</td><td>${fixed(c.sem, 4)}</td>` +
        `<td>${c.diff === null ? '—' : (c.diff > 0 ? '+' : '') + c.diff.toFixed(4)}</td>` +
        `<td>${c.p === null ? '—' : c.p.toExponential(2)}${star}</td></tr>`;
    });
    $('cells').innerHTML = `<tr>${head}</tr>` + body.join('');
    $('page').textContent = `rows ${rows.length ? page * PAGE + 1 : 0}–${Math.min(rows.length, (page + 1) * PAGE)} of ${rows.length}, page ${page + 1} of ${pages}`;
  }
  $('cells').addEventListener('click', e => {
    const th = e.target.closest('th');
    if (th) {
      const k = +th.dataset.col;
      sort = { col: k, dir: sort.col === k ? -sort.dir : 1 };
      return schedule();
    }
    const tr = e.target.closest('tr.row');
    if (tr) {
      picked = +tr.dataset.cell === picked ? null : +tr.dataset.cell;
      schedule();
    }
  });
  $('prev').addEventListener('click', () => { page = Math.max(0, page - 1); schedule(); });
  $('next').addEventListener('click', () => { page++; schedule(); });
  $('filter').addEventListener('input', e => { filter = e.target.value.trim().toLowerCase(); page = 0; schedule(); });
  $('clear').addEventListener('click', () => { brushes.clear(); filter = ''; $('filter').value = ''; picked = null; schedule(); });

  function drawTrials() {
    if (picked === null) return ($('trials').innerHTML = '');
    const c = cells[picked];
    let h = `<h3>Trials of ${escape(cellName(c))} (${escape(c.group)})</h3><table><tr><th>replicate</th><th>trial_id</th><th>final error</th></tr>`;
    for (let t = c.first; t < c.first + c.trials; t++) {
      const e = D.trials.final[t];
      h += `<tr><td>${D.trials.replicate[t]}</td><td>${D.trials.id[t]}</td><td>${e === null ? 'diverged' : e.toFixed(4)}</td></tr>`;
    }
    $('trials').innerHTML = h + '</table>';
  }

  let pending = false;
  function schedule() {
    if (pending) return;
    pending = true;
    requestAnimationFrame(() => { pending = false; render(); });
  }
  function render() {
    const chosen = cells.filter(selected);
    const trials = chosen.reduce((s, c) => s + c.n, 0);
    $('selection').textContent = `${chosen.length} of ${cells.length} cells selected (${trials} finished trials)`;
    document.body.dataset.selectedCells = chosen.length;
    document.body.dataset.selectedTrials = trials;
    drawParallel();
    drawCurves(chosen);
    drawTable(chosen);
    drawTrials();
  }

  // The checks' and the console's handle: brush an axis in its own units.
  // A brush of `key` (an axis's name, or final_error) over [lo, hi] in the
  // axis's own units; on a log axis a bound ≤ 0 reaches its bottom. A key or
  // level the page does not have is an error.
  function brushOf(key, lo, hi) {
    const i = axes.findIndex((a, k) => a.name === key || (key === 'final_error' && k === axes.length - 1));
    if (i < 0) throw new Error(`no axis ${key}; the axes are ${axes.map(a => a.name).join(', ')}`);
    const a = axes[i];
    const bound = v => {
      const x = a.numeric ? +v : v;
      if (a.numeric && a.log && x <= 0) return -Infinity;
      const p = position(a, x);
      if (p === null || Number.isNaN(p)) throw new Error(`${key} has no level ${v}`);
      return p;
    };
    const [p, q] = [bound(lo), bound(hi)];
    return [i, [Math.min(p, q), Math.max(p, q)]];
  }
  window.hfsweep = {
    brush(key, lo, hi) {
      brushes.set(...brushOf(key, lo, hi));
      render();
      return +document.body.dataset.selectedCells;
    },
    clear() { brushes.clear(); render(); },
  };
  let hash = '';
  try {
    hash = decodeURIComponent(location.hash);
  } catch (e) {
    console.warn(`ignoring the URL's fragment: ${e}`);
  }
  for (const b of hash.replace(/(^#|&)pick=\d+/, (_, lead) => (lead === '#' ? '#' : '')).replace(/^#&?/, '').replace(/^brush=/, '').split(';')) {
    const m = b.match(/^([^:]+):([^:]+):([^:]+)$/);
    if (!m) continue;
    try {
      brushes.set(...brushOf(m[1], m[2], m[3]));
    } catch (e) {
      console.warn(`ignoring the brush ${b}: ${e.message}`);
    }
  }
  render();
  document.body.dataset.renderMs = Math.round(performance.now());
  document.body.dataset.axes = JSON.stringify(axes.map(a => ({
    name: a.name,
    ticks: a.ticks.map(t => t[1]),
    outside: cells.filter(c => c.pos[axes.indexOf(a)] !== null && (c.pos[axes.indexOf(a)] < 0 || c.pos[axes.indexOf(a)] > 1)).length,
  })));
  window.addEventListener('resize', () => { parSize = curvesSize = null; schedule(); });
  window.addEventListener('load', () => {
    const ok = [...document.querySelectorAll('figure svg')].filter(s => s.getBBox().width > 0 && s.querySelectorAll('*').length > 10);
    document.body.dataset.figuresRendered = ok.length;
  });
})();
