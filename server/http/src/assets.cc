// The dashboard's script and style sheet, embedded (no build step, no CDN,
// no file the client names: StaticAsset looks names up in this table).
#include <array>
#include <string_view>

#include "dashboard.h"

namespace servobench::server::http {
namespace {

constexpr std::string_view kStyle = R"css(
body{font:14px/1.4 system-ui,sans-serif;margin:0;color:#222;background:#fafafa}
nav{background:#263238;color:#fff;padding:8px 16px;display:flex;gap:16px;align-items:center}
nav a{color:#cfd8dc;text-decoration:none}nav span{margin-left:auto;color:#90a4ae;font-size:12px}
main{padding:8px 16px}h1{font-size:20px}h2{font-size:16px;margin-top:24px}h2 small{font-weight:normal;color:#555}
table{border-collapse:collapse;margin:8px 0;background:#fff}th,td{border:1px solid #ddd;padding:3px 8px;text-align:left}
th{background:#eceff1}td.num{text-align:right;font-variant-numeric:tabular-nums}
.good{background:#e8f5e9;color:#1b5e20}.warn{background:#fff8e1;color:#8d6e00}.bad{background:#ffebee;color:#b71c1c}
.grid{display:flex;flex-wrap:wrap;gap:12px}.chart{background:#fff;border:1px solid #ddd}
.chart .ct{font-weight:bold;font-size:13px}.chart .tick,.chart .legend{font-size:11px;fill:#444}.chart .axis{font-size:12px}
.chart .frame{fill:none;stroke:#999}.chart .grid{stroke:#eee}.chart .mark{stroke:#888;stroke-dasharray:2,3}
.chart .bar{fill:#4e79a7}.chart .box{fill:#a0cbe8;stroke:#4e79a7}.chart .median{stroke:#e15759;stroke-width:2}
.chart .goal{stroke:#e15759;stroke-width:2;fill:none}
.field-error{color:#b71c1c;white-space:pre-wrap}code.copy{user-select:all;font-size:12px}
.filters input,.filters select{margin-right:6px}.note,.live{color:#666;font-size:12px}.reason{color:#555}
)css";

constexpr std::string_view kScript = R"js(
'use strict';
function $(s, r) { return (r || document).querySelector(s); }
function all(s, r) { return Array.from((r || document).querySelectorAll(s)); }
function cls(state) {
  if (state === 'finished' || state === 'converged') return 'good';
  if (['running', 'queued', 'cancelled', 'interrupted', 'not_converged', 'lost_target'].includes(state)) return 'warn';
  return 'bad';
}
async function postJson(url, body) {
  const r = await fetch(url, {method: 'POST', headers: {'Content-Type': 'application/json'},
                              body: JSON.stringify(body || {}), credentials: 'same-origin'});
  let j = {};
  try { j = await r.json(); } catch (e) { j = {message: 'HTTP ' + r.status}; }
  return {ok: r.ok, status: r.status, body: j};
}
function setState(row, state, progress) {
  const s = $('[data-field=state]', row);
  if (s) { s.textContent = state; s.className = 'state ' + cls(state); }
  const p = $('[data-field=progress]', row);
  if (p) {
    p.textContent = '';
    if (progress) {
      const bar = document.createElement('progress');
      bar.max = Math.max(1, progress.total); bar.value = progress.done;
      p.appendChild(bar);
      p.appendChild(document.createTextNode(' ' + Math.floor(100 * progress.done / Math.max(1, progress.total)) + '%'));
    }
  }
}
function live() {
  const rows = all('[data-job]');
  if (!rows.length || !window.EventSource) return;
  let active = new Set();
  const es = new EventSource('/api/events');
  const note = $('#live');
  es.addEventListener('jobs', (ev) => {
    if (note) note.textContent = 'live updates: on (' + new Date().toLocaleTimeString() + ')';
    const jobs = JSON.parse(ev.data);
    const now = new Set(jobs.map((j) => j.job_id));
    for (const j of jobs) {
      for (const row of all('[data-job="' + CSS.escape(j.job_id) + '"]')) setState(row, j.state, j);
    }
    for (const id of active) {
      if (now.has(id)) continue;
      for (const row of all('[data-job="' + CSS.escape(id) + '"]')) {
        if (row.dataset.reload) { location.reload(); return; }
        fetch('/api/jobs/' + encodeURIComponent(id)).then((r) => r.json()).then((j) => setState(row, j.state, null));
      }
    }
    active = now;
  });
  es.onerror = () => { if (note) note.textContent = 'live updates: reconnecting…'; };
}
function plots() {
  for (const div of all('.plots[data-src]')) {
    fetch(div.dataset.src).then((r) => r.text()).then((html) => { div.innerHTML = html; })
      .catch((e) => { div.textContent = 'plots failed: ' + e; });
  }
}
function actions() {
  for (const b of all('button[data-post]')) {
    b.addEventListener('click', async (ev) => {
      ev.preventDefault();
      const r = await postJson(b.dataset.post);
      const out = $('#action-result');
      if (r.ok && b.dataset.follow && r.body.url) { location.href = r.body.url; return; }
      if (out) out.textContent = r.ok ? 'done' : (r.body.code + ': ' + r.body.message);
    });
  }
}
function fieldOf(message) {
  if (/^submit\.options\.seed/.test(message)) return 'seed';
  if (/^(submit\.options\.trials|montecarlo\.trials)/.test(message)) return 'trials';
  if (/^submit\.(kind|options)/.test(message) || /^submit: /.test(message)) return 'other';
  return 'scenario';
}
function submitForm() {
  const form = $('#submit-form');
  if (!form) return;
  const file = $('#scenario-file');
  file.addEventListener('change', () => {
    const f = file.files[0];
    if (f) f.text().then((t) => { form.scenario.value = t; });
  });
  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    for (const e of all('.field-error', form)) e.textContent = '';
    const body = {scenario: form.scenario.value, kind: form.kind.value, options: {}};
    const num = (v) => (/^\d+$/.test(v) ? Number(v) : v);
    if (form.seed.value.trim()) body.options.seed = num(form.seed.value.trim());
    if (form.trials.value.trim()) body.options.trials = num(form.trials.value.trim());
    const r = await postJson('/api/jobs', body);
    if (r.ok) { location.href = r.body.url; return; }
    const where = $('#err-' + fieldOf(r.body.message || ''));
    where.textContent = r.body.code + ': ' + r.body.message;
  });
}
function loginForm() {
  const form = $('#login-form');
  if (!form) return;
  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    const r = await postJson('/login', {token: form.token.value});
    if (r.ok) { location.href = '/jobs'; return; }
    $('#err-token').textContent = r.body.message;
  });
}
live(); plots(); actions(); submitForm(); loginForm();
)js";

struct Asset {
  std::string_view name, type, body;
};
constexpr std::array<Asset, 2> kAssets{{{"style.css", "text/css; charset=utf-8", kStyle},
                                        {"app.js", "text/javascript; charset=utf-8", kScript}}};

}  // namespace

Response StaticAsset(const std::string& name) {
  for (const Asset& a : kAssets) {
    if (a.name == name) {
      Response r;
      r.content_type = std::string(a.type);
      r.body = std::string(a.body);
      r.headers.emplace_back("Cache-Control", "max-age=300");
      return r;
    }
  }
  return ApiError(404, "not_found", "no static file '" + name + "'");
}

}  // namespace servobench::server::http
