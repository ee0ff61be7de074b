// The league dashboard: read-only pages over the coordinator's JSON API (/api/...), live
// updates from its server-sent events (/api/events) and a replay viewer for finished matches.
// Plain browser JavaScript: no build step, no network beyond the coordinator.
"use strict";

// ------------------------------------------------------------------ API and helpers

// Where the coordinator's reads need a token, the browser signs in once with the dashboard's
// read-only token: POST /api/session sets an HttpOnly cookie that every read and the event
// stream then carry. No token is ever put in a URL.
async function api(path) {
  const r = await fetch(path, { credentials: "same-origin" });
  const text = await r.text();
  let body;
  try { body = JSON.parse(text); } catch (_) { body = { error: text }; }
  if (r.status === 401) showSignIn();
  if (!r.ok) throw new Error((body && body.error) || r.statusText);
  return body;
}

let signInShown = false;
function showSignIn() {
  if (signInShown) return;
  signInShown = true;
  const input = h("input", { type: "password", id: "sign-in-token", autocomplete: "current-password", placeholder: "dashboard token" });
  const msg = h("p", { class: "muted", id: "sign-in-msg" }, "This league's data needs its dashboard token.");
  const form = h("form", { id: "sign-in", class: "sign-in" }, msg, input, h("button", { type: "submit" }, "Sign in"));
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const r = await fetch("/api/session", {
      method: "POST",
      credentials: "same-origin",
      headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ token: input.value }),
    });
    if (r.ok) location.reload();
    else msg.textContent = "Not the dashboard token.";
  });
  document.getElementById("view").replaceChildren(h("h2", {}, "Sign in"), form);
}

// h("a", {href: "#/"}, "text", child, ...): an element.
function h(tag, attrs, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v === undefined || v === null || v === false) continue;
    if (k === "class") el.className = v;
    else if (k.startsWith("on")) el.addEventListener(k.slice(2), v);
    else el.setAttribute(k, v === true ? "" : v);
  }
  for (const c of children.flat()) {
    if (c === undefined || c === null || c === false) continue;
    el.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return el;
}

const fmt = {
  n: (x, d = 0) => (x === undefined || x === null || Number.isNaN(x)) ? "–" : Number(x).toFixed(d),
  pct: (x, d = 1) => (100 * x).toFixed(d) + " %",
  time: (ms) => ms ? new Date(Number(ms)).toLocaleString() : "–",
  ago: (ms) => {
    if (!ms) return "–";
    const s = Math.max(0, (Date.now() - Number(ms)) / 1000);
    if (s < 60) return s.toFixed(0) + " s ago";
    if (s < 3600) return (s / 60).toFixed(0) + " min ago";
    if (s < 86400) return (s / 3600).toFixed(1) + " h ago";
    return (s / 86400).toFixed(1) + " d ago";
  },
  short: (id) => id && id.length > 14 ? id.slice(0, 14) + "…" : id,
};

function kindText(k) {
  const kind = k && k.kind;
  if (!kind) return "?";
  if ("idle" in kind) return "idle";
  if ("tracker" in kind) return "tracker";
  if ("planner" in kind) {
    const p = kind.planner;
    const shots = p.shots === 1 ? ", placed shots" : "";
    return p.skill_noise ? `planner (noise ${p.skill_noise}${shots})` : `planner${shots}`;
  }
  if ("policy" in kind) return "policy " + kind.policy.checkpoint_sha256.slice(0, 12);
  return Object.keys(kind)[0];
}

function badge(text) { return h("span", { class: "badge " + text }, text); }

function table(head, rows, attrs) {
  return h("table", attrs || {},
    h("thead", {}, h("tr", {}, head.map(([t, cls]) => h("th", { class: cls }, t)))),
    h("tbody", {}, rows));
}

function panel(...children) { return h("div", { class: "panel" }, ...children); }

function errorBox(e) { return h("p", { class: "error" }, String(e.message || e)); }

// Player names by id, refreshed with each page that lists players.
const names = new Map();
async function loadNames() {
  const r = await api("/api/players");
  for (const p of r.players) names.set(p.player_id, p.name);
  return r;
}
const nameOf = (id) => names.get(id) || id;
const playerLink = (id, version) =>
  h("a", { href: "#/players/" + encodeURIComponent(id) }, nameOf(id) + (version ? " v" + version : ""));

// ------------------------------------------------------------------ status cards

async function renderStatus() {
  const box = document.getElementById("status");
  try {
    const s = await api("/api/status");
    const st = s.status;
    const card = (k, v, id) => h("div", { class: "card", id }, h("div", { class: "k" }, k), h("div", { class: "v" }, v));
    box.replaceChildren(
      card("workers alive", `${st.workers_alive} (${st.cores_alive} cores)`, "card-workers"),
      card("queue", st.queue_depth, "card-queue"),
      card("leases active", st.leases_active, "card-leases"),
      card("matches done", st.matches_done, "card-done"),
      card("per minute", fmt.n(st.matches_per_minute, 1), "card-rate"),
      card("failed", st.matches_failed, "card-failed"),
      card("Bradley-Terry fit", s.bt_computed_ms ? `${s.bt_matches} matches, ${fmt.ago(s.bt_computed_ms)}` : "not yet", "card-bt"),
    );
    document.getElementById("foot").textContent =
      `arena ${st.arena_version} · config ${st.config_hash.slice(0, 12)} · updated ${new Date().toLocaleTimeString()}`;
  } catch (e) {
    box.replaceChildren(errorBox(e));
  }
}

// ------------------------------------------------------------------ leaderboard

// A Bradley-Terry interval as text: an end the games do not bound (null: the version never
// won, never lost, or is not linked to the anchor) is open.
function ciText(r) {
  if (!r.bt_fitted) return "–";
  const [a, b] = [r.bt_lo95, r.bt_hi95];
  if (a == null && b == null) return "open";
  if (a == null) return `< ${fmt.n(b)}`;
  if (b == null) return `> ${fmt.n(a)}`;
  return `[${fmt.n(a)}, ${fmt.n(b)}]`;
}

function ciBar(r, lo, hi) {
  const span = Math.max(hi - lo, 1);
  const x = (v) => (100 * (v - lo) / span).toFixed(2) + "%";
  // An open end runs to the chart's edge, drawn faded on that side.
  const a = r.bt_lo95 ?? lo;
  const b = r.bt_hi95 ?? hi;
  const open = (r.bt_lo95 == null ? " open-lo" : "") + (r.bt_hi95 == null ? " open-hi" : "");
  const el = h("span", { class: "ci", title: ciText(r) });
  el.append(h("span", { class: "bar" + open, style: `left:${x(a)};width:calc(${x(b)} - ${x(a)})` }));
  if (lo <= 1000 && 1000 <= hi) el.append(h("span", { class: "anchor", style: `left:${x(1000)}`, title: "anchor 1000" }));
  el.append(h("span", { class: "dot", style: `left:calc(${x(r.bt)} - 1px)` }));
  return el;
}

const feed = [];
function feedItem(name, ev) {
  const e = ev.event || {};
  const t = new Date(Number(ev.time_ms)).toLocaleTimeString();
  if (e.match_finished) {
    const m = e.match_finished;
    const [a, b] = m.sides;
    return h("li", {}, `${t} `, h("a", { href: "#/matches/" + m.match_id }, "match"), ` ${nameOf(a.player_id)} v${a.version} ${m.score[0]}–${m.score[1]} ${nameOf(b.player_id)} v${b.version}`);
  }
  if (e.rating_changed) {
    const r = e.rating_changed;
    return h("li", {}, `${t} rating ${r.name} v${r.version}: Elo ${fmt.n(r.elo)}`);
  }
  if (e.version_published) return h("li", {}, `${t} ${nameOf(e.version_published.player_id)} published v${e.version_published.version}`);
  if (e.evaluation_finished) return h("li", {}, `${t} evaluation of ${nameOf(e.evaluation_finished.player_id)} ${e.evaluation_finished.status}`);
  if (e.promotion_decided) return h("li", {}, `${t} promotion of ${nameOf(e.promotion_decided.player_id)} v${e.promotion_decided.candidate_version}: ${e.promotion_decided.status}`);
  return h("li", {}, `${t} ${name}`);
}

async function renderLeaderboard(view) {
  await loadNames();
  const r = await api("/api/ratings");
  const rated = r.ratings;
  const ends = (k) => rated.flatMap((x) => [x.bt, x[k]]).filter((v) => v != null);
  const lo = Math.min(1000, ...ends("bt_lo95")) - 20;
  const hi = Math.max(1000, ...ends("bt_hi95")) + 20;
  const rows = rated.map((x, i) => h("tr", { "data-player": x.player_id, "data-version": x.version },
    h("td", { class: "num" }, i + 1),
    h("td", {}, playerLink(x.player_id)),
    h("td", { class: "num" }, x.version),
    h("td", { class: "num" }, fmt.n(x.bt)),
    h("td", {}, ciBar(x, lo, hi), " ", h("span", { class: "muted" }, ciText(x))),
    h("td", { class: "num" }, fmt.n(x.elo)),
    h("td", { class: "num" }, x.games),
    h("td", { class: "num" }, `${x.wins}–${x.losses}`),
    h("td", { class: "num" }, `${x.points_won}–${x.points_lost}`),
  ));
  const fit = r.bt_computed_ms
    ? `Ordered by the Bradley-Terry fit over ${r.bt_matches} matches (${fmt.ago(r.bt_computed_ms)}); 95 % bootstrap intervals, the anchor at 1000; an interval is open (< or >) on a side the games do not bound, and the estimate there is the prior's.`
    : "Ordered by Elo until the first Bradley-Terry fit lands.";
  view.replaceChildren(
    h("h2", {}, "Leaderboard"),
    h("p", { class: "muted" }, fit),
    panel(rated.length ? table(
      [["#", "num"], ["player"], ["version", "num"], ["Bradley-Terry", "num"], ["95 % interval"], ["Elo", "num"], ["games", "num"], ["won–lost", "num"], ["points", "num"]],
      rows, { id: "leaderboard" }) : h("p", { class: "muted" }, "No rated players yet.")),
    h("h3", {}, "Live"),
    panel(h("ul", { class: "feed", id: "feed" }, feed.length ? feed.slice() : h("li", { class: "muted" }, "Waiting for events…"))),
  );
}

// ------------------------------------------------------------------ player

function lineChart(canvas, series, opts) {
  const dpr = window.devicePixelRatio || 1;
  const w = canvas.clientWidth || 900, ht = canvas.clientHeight || 320;
  canvas.width = w * dpr; canvas.height = ht * dpr;
  const g = canvas.getContext("2d");
  g.scale(dpr, dpr);
  g.clearRect(0, 0, w, ht);
  const pts = series.flatMap((s) => s.points);
  if (!pts.length) {
    g.fillStyle = "#6b7383"; g.font = "14px system-ui"; g.fillText(opts.empty || "No data yet.", 20, 30);
    return;
  }
  const pad = { l: 56, r: 16, t: 14, b: 34 };
  let [x0, x1] = [Math.min(...pts.map((p) => p[0])), Math.max(...pts.map((p) => p[0]))];
  let [y0, y1] = [Math.min(...pts.map((p) => p[1]), ...(opts.hlines || [])), Math.max(...pts.map((p) => p[1]), ...(opts.hlines || []))];
  if (x1 === x0) x1 = x0 + 1;
  const ypad = Math.max((y1 - y0) * 0.08, 5); y0 -= ypad; y1 += ypad;
  const X = (x) => pad.l + (w - pad.l - pad.r) * (x - x0) / (x1 - x0);
  const Y = (y) => ht - pad.b - (ht - pad.t - pad.b) * (y - y0) / (y1 - y0);
  g.strokeStyle = "#e2e5ea"; g.fillStyle = "#6b7383"; g.font = "12px system-ui"; g.lineWidth = 1;
  for (let i = 0; i <= 4; i++) {
    const y = y0 + (y1 - y0) * i / 4;
    g.beginPath(); g.moveTo(pad.l, Y(y)); g.lineTo(w - pad.r, Y(y)); g.stroke();
    g.fillText(y.toFixed(0), 8, Y(y) + 4);
  }
  for (let i = 0; i <= 4; i++) {
    const x = x0 + (x1 - x0) * i / 4;
    g.fillText(opts.xfmt ? opts.xfmt(x) : x.toFixed(0), Math.min(X(x) - 20, w - 90), ht - 12);
  }
  for (const v of opts.hlines || []) {
    g.strokeStyle = "#999"; g.setLineDash([4, 4]);
    g.beginPath(); g.moveTo(pad.l, Y(v)); g.lineTo(w - pad.r, Y(v)); g.stroke(); g.setLineDash([]);
  }
  series.forEach((s, i) => {
    g.strokeStyle = s.color || PALETTE[i % PALETTE.length]; g.lineWidth = 2;
    g.beginPath();
    s.points.forEach((p, k) => (k ? g.lineTo(X(p[0]), Y(p[1])) : g.moveTo(X(p[0]), Y(p[1]))));
    g.stroke();
    g.fillStyle = g.strokeStyle;
    g.fillText(s.label, w - pad.r - 70, pad.t + 14 * (i + 1));
  });
}
const PALETTE = ["#1f6feb", "#d1495b", "#2a9d5b", "#e09f3e", "#7b4ea3", "#2e86ab", "#8c564b", "#444"];

async function renderPlayer(view, id) {
  await loadNames();
  const p = await api("/api/players/" + encodeURIComponent(id));
  const pl = p.player;
  const rating = (v) => p.ratings.find((r) => r.version === v);
  const versions = p.versions.map((v) => {
    const r = rating(v.version);
    return h("tr", {},
      h("td", { class: "num" }, v.version),
      h("td", {}, v.checkpoint_sha256 ? v.checkpoint_sha256.slice(0, 16) : "scripted"),
      h("td", {}, fmt.time(v.created_ms)),
      h("td", { class: "num" }, r ? fmt.n(r.bt) : "–"),
      h("td", {}, r ? ciText(r) : "–"),
      h("td", { class: "num" }, r ? fmt.n(r.elo) : "–"),
      h("td", { class: "num" }, r ? r.games : 0));
  });
  const canvas = h("canvas", { class: "chart", id: "history" });
  const recent = h("div", {}, h("p", { class: "muted" }, "Loading matches…"));
  view.replaceChildren(
    h("h2", {}, pl.name, " ", badge(pl.role), pl.retired ? badge("retired") : ""),
    panel(h("dl", { class: "kv" },
      h("dt", {}, "kind"), h("dd", {}, kindText(pl.kind)),
      h("dt", {}, "id"), h("dd", {}, pl.player_id),
      h("dt", {}, "followed version"), h("dd", {}, pl.current_version),
      h("dt", {}, "latest version"), h("dd", {}, pl.latest_version),
      h("dt", {}, "created"), h("dd", {}, fmt.time(pl.created_ms)))),
    h("h3", {}, "Elo over time, per version"),
    panel(canvas),
    h("h3", {}, "Versions"),
    panel(table([["version", "num"], ["checkpoint"], ["published"], ["Bradley-Terry", "num"], ["95 %"], ["Elo", "num"], ["games", "num"]], versions)),
    h("h3", {}, "Recent matches"),
    recent,
  );
  const byVersion = new Map();
  for (const pt of p.history) {
    if (!byVersion.has(pt.version)) byVersion.set(pt.version, []);
    byVersion.get(pt.version).push([Number(pt.time_ms), pt.elo]);
  }
  lineChart(canvas, [...byVersion].map(([v, pts]) => ({ label: "v" + v, points: pts.sort((a, b) => a[0] - b[0]) })), {
    hlines: [1000], xfmt: (x) => new Date(x).toLocaleTimeString(), empty: "No rated matches yet.",
  });
  canvas.dataset.points = String(p.history.length);
  const m = await api("/api/matches?player=" + encodeURIComponent(id) + "&page_size=20");
  recent.replaceChildren(panel(matchTable(m.matches)));
}

// ------------------------------------------------------------------ matches

function matchTable(list) {
  const rows = list.map((m) => {
    const [a, b] = m.sides;
    const score = m.status === "done" ? `${m.score[0]}–${m.score[1]}` : "";
    return h("tr", { "data-match": m.match_id, "data-status": m.status },
      h("td", {}, h("a", { href: "#/matches/" + m.match_id }, fmt.short(m.match_id))),
      h("td", { class: m.status === "done" && m.winner === 0 ? "side-a" : "" }, playerLink(a.player_id, a.version)),
      h("td", { class: "num score-cell" }, score),
      h("td", { class: m.status === "done" && m.winner === 1 ? "side-b" : "" }, playerLink(b.player_id, b.version)),
      h("td", {}, badge(m.status)),
      h("td", { class: "num" }, m.sim_duration_s ? fmt.n(m.sim_duration_s, 0) + " s" : ""),
      h("td", {}, m.finished_ms ? fmt.ago(m.finished_ms) : fmt.ago(m.created_ms)),
      h("td", { class: "muted" }, fmt.short(m.worker_id)));
  });
  return rows.length
    ? table([["match"], ["side A"], ["score", "num"], ["side B"], ["status"], ["simulated", "num"], ["when"], ["worker"]], rows, { id: "matches" })
    : h("p", { class: "muted" }, "No matches.");
}

async function renderMatches(view, query) {
  const players = await loadNames();
  const player = query.get("player") || "";
  const status = query.get("status") || "";
  const go = (p, s) => { location.hash = "#/matches?" + new URLSearchParams({ player: p, status: s }); };
  const pick = h("select", { id: "filter-player", onchange: (e) => go(e.target.value, status) },
    h("option", { value: "" }, "every player"),
    players.players.map((p) => h("option", { value: p.player_id, selected: p.player_id === player }, p.name)));
  const st = h("select", { id: "filter-status", onchange: (e) => go(player, e.target.value) },
    ["", "done", "failed", "leased", "pending"].map((s) => h("option", { value: s, selected: s === status }, s || "every status")));
  const list = h("div", {});
  const more = h("button", { id: "more" }, "Load more");
  let token = "";
  const shown = [];
  async function page() {
    const q = new URLSearchParams({ page_size: "100" });
    if (player) q.set("player", player);
    if (token) q.set("page_token", token);
    const r = await api("/api/matches?" + q);
    shown.push(...r.matches.filter((m) => !status || m.status === status));
    token = r.next_page_token;
    list.replaceChildren(matchTable(shown));
    more.hidden = !token;
  }
  more.addEventListener("click", page);
  view.replaceChildren(
    h("h2", {}, "Matches"),
    h("div", { class: "filters" }, "Player ", pick, " Status ", st),
    panel(list, more),
  );
  await page();
}

// ------------------------------------------------------------------ one match and its replay

function eventText(e) {
  const side = (s) => s === "A" ? "A" : "B";
  switch (e.kind) {
    case "serve": return `serve ${e.serve_index + 1} by ${side(e.server)}`;
    case "contact": return `${side(e.player)} hits` + (e.legal ? "" : " (illegal)");
    case "bounce": return `bounce on ${side(e.side)}'s half`;
    case "net": return "net";
    case "floor": return "floor";
    case "body_hit": return `ball hits ${side(e.player)}'s body`;
    case "table_touch": return `${side(e.player)} touches the table`;
    case "fall": return `${side(e.player)} falls`;
    case "valid_return": return `${side(e.player)}: valid return`;
    case "let": return `let (${e.reason.replaceAll("_", " ")})`;
    case "point": return `point to ${side(e.winner)} (${e.reason.replaceAll("_", " ")})`;
    case "game_won": return `game to ${side(e.winner)} (${e.games[0]}–${e.games[1]})`;
    case "match_won": return `match to ${side(e.winner)}`;
    default: return e.kind;
  }
}

async function renderMatch(view, id) {
  await loadNames();
  const m = await api("/api/matches/" + encodeURIComponent(id));
  const [a, b] = m.sides;
  const ev = m.events || { contacts: [], valid_returns: [] };
  const pair = (x) => x && x.length === 2 ? `${x[0]} – ${x[1]}` : "–";
  const viewer = h("div", { class: "viewer", id: "viewer" });
  view.replaceChildren(
    h("h2", {}, "Match ", h("span", { class: "muted" }, m.match_id), " ", badge(m.status)),
    panel(
      h("div", { class: "hud" },
        h("span", { class: "side-a" }, playerLink(a.player_id, a.version), " (A)"),
        h("span", { class: "score", id: "score" }, m.status === "done" ? `${m.score[0]} – ${m.score[1]}` : "–"),
        h("span", { class: "side-b" }, playerLink(b.player_id, b.version), " (B)")),
      h("dl", { class: "kv" },
        h("dt", {}, "kinds"), h("dd", {}, `${kindText(a.kind)} vs ${kindText(b.kind)}`),
        h("dt", {}, "rallies (lets)"), h("dd", {}, `${ev.rallies || 0} (${ev.lets || 0})`),
        h("dt", {}, "contacts A – B"), h("dd", {}, pair(ev.contacts)),
        h("dt", {}, "valid returns A – B"), h("dd", {}, pair(ev.valid_returns)),
        h("dt", {}, "falls A – B"), h("dd", {}, pair(ev.falls)),
        h("dt", {}, "simulated"), h("dd", {}, fmt.n(m.sim_duration_s, 1) + " s"),
        h("dt", {}, "seed"), h("dd", {}, m.seed_text || m.seed),
        h("dt", {}, "arena"), h("dd", {}, `${m.arena_version} · config ${m.config_hash.slice(0, 12)}`),
        h("dt", {}, "events hash"), h("dd", {}, ev.events_sha256 || "–"),
        h("dt", {}, "worker"), h("dd", {}, m.worker_id || "–"),
        h("dt", {}, "finished"), h("dd", {}, fmt.time(m.finished_ms)),
        m.failure ? [h("dt", {}, "failure"), h("dd", { class: "error" }, m.failure)] : null)),
    h("h3", {}, "Replay"),
    panel(viewer),
  );
  if (m.status !== "done") {
    viewer.replaceChildren(h("p", { class: "muted" }, "Only finished matches replay."));
    return;
  }
  viewer.replaceChildren(h("p", { class: "muted" }, "Re-simulating the match on the coordinator…"));
  let track;
  try {
    track = await api("/api/matches/" + encodeURIComponent(id) + "/replay");
  } catch (e) {
    viewer.replaceChildren(errorBox(e));
    return;
  }
  if (currentReplay) currentReplay.stop();
  currentReplay = new Replay(viewer, track, ev.events_sha256);
}

let currentReplay = null;

class Replay {
  constructor(box, track, storedHash) {
    this.t = track;
    this.n = track.t_s.length;
    this.links = track.link_names.length;
    this.frame = 0;
    this.playing = true;
    this.speed = 1;
    this.clock = 0;
    this.canvas = h("canvas", { id: "replay", width: 1100, height: 820, "data-frame": "0" });
    this.play = h("button", { id: "play", onclick: () => this.toggle() }, "Pause");
    this.scrub = h("input", { type: "range", id: "scrub", min: 0, max: Math.max(0, this.n - 1), value: 0,
      oninput: (e) => { this.frame = Number(e.target.value); this.clock = this.t.t_s[this.frame] - this.t.t_s[0]; this.draw(); } });
    this.speedSel = h("select", { id: "speed", onchange: (e) => { this.speed = Number(e.target.value); } },
      [0.1, 0.25, 0.5, 1, 2, 4, 8].map((s) => h("option", { value: s, selected: s === 1 }, s + "×")));
    this.timeLabel = h("span", { id: "replay-time", class: "muted" });
    this.scoreLabel = h("span", { class: "score", id: "replay-score" });
    this.eventLabel = h("span", { class: "event", id: "replay-event" });
    const faithful = storedHash && storedHash === track.events_sha256;
    box.replaceChildren(
      h("div", { class: "hud" }, this.scoreLabel, this.eventLabel),
      this.canvas,
      h("div", { class: "controls" }, this.play, this.scrub, "speed ", this.speedSel, this.timeLabel),
      h("p", { class: "muted", id: "replay-check" },
        faithful ? "Replayed events hash equals the stored one: this is the match as it was played."
          : `Replayed events hash ${track.events_sha256.slice(0, 16)} differs from the stored one.`,
        track.truncated ? " (Frames after the track's limit are left out.)" : ""),
    );
    this.last = performance.now();
    this.raf = requestAnimationFrame((t) => this.tick(t));
  }

  stop() { cancelAnimationFrame(this.raf); this.stopped = true; }

  toggle() {
    this.playing = !this.playing;
    if (this.playing && this.frame >= this.n - 1) { this.frame = 0; this.clock = 0; }
    this.play.textContent = this.playing ? "Pause" : "Play";
  }

  tick(now) {
    if (this.stopped || !document.body.contains(this.canvas)) return;
    const dt = Math.min(0.1, (now - this.last) / 1000);
    this.last = now;
    if (this.playing && this.n > 0) {
      this.clock += dt * this.speed;
      const t0 = this.t.t_s[0];
      while (this.frame < this.n - 1 && this.t.t_s[this.frame + 1] - t0 <= this.clock) this.frame++;
      if (this.frame >= this.n - 1) { this.playing = false; this.play.textContent = "Play"; }
      this.scrub.value = this.frame;
    }
    this.draw();
    this.draws = (this.draws || 0) + 1;
    this.canvas.dataset.draws = String(this.draws);
    this.raf = requestAnimationFrame((t) => this.tick(t));
  }

  // The score and the latest event at the current frame's time.
  hud(ts) {
    let score = [0, 0];
    for (const [t, s] of this.t.scores) { if (t <= ts) score = s; else break; }
    let last = null;
    for (const e of this.t.events) { if (e.t_s <= ts) last = e; else break; }
    this.scoreLabel.textContent = `${score[0]} – ${score[1]}`;
    this.eventLabel.textContent = last ? `${last.t_s.toFixed(2)} s: ${eventText(last.event)}` : "";
    this.timeLabel.textContent = `${ts.toFixed(2)} s of ${this.t.t_s[this.n - 1].toFixed(1)} s`;
  }

  draw() {
    const c = this.canvas, g = c.getContext("2d");
    const W = c.width, H = c.height;
    g.clearRect(0, 0, W, H);
    if (!this.n) return;
    const k = this.frame;
    c.dataset.frame = String(k);
    this.hud(this.t.t_s[k]);
    const tab = this.t.table;
    const L = tab.length_m, Wd = tab.width_m, Z = tab.height_m;
    // Two views over x in [-3.3, 3.3] m: top (x, y in [-1.7, 1.7]) in the upper half, side
    // (x, z in [0, 2.1]) in the lower, each at the largest scale that fits its half.
    const half = H / 2, sx = (W - 40) / 6.6;
    const top = { cx: W / 2, cy: half / 2 + 8, s: Math.min(sx, (half - 30) / 3.4) };
    const side = { cx: W / 2, base: H - 20, s: Math.min(sx, (half - 40) / 2.1) };
    const T = (x, y) => [top.cx + x * top.s, top.cy - y * top.s];
    const S = (x, z) => [side.cx + x * side.s, side.base - z * side.s];
    g.font = "13px system-ui"; g.fillStyle = "#6b7383";
    g.fillText("top view", 12, 20);
    g.fillText("side view", 12, half + 20);
    g.strokeStyle = "#e2e5ea"; g.lineWidth = 1;
    g.beginPath(); g.moveTo(0, half); g.lineTo(W, half); g.stroke();
    // Table, top: surface, white lines, the net across.
    g.fillStyle = "#1b4f72";
    let [x0, y0] = T(-L / 2, Wd / 2);
    g.fillRect(x0, y0, L * top.s, Wd * top.s);
    g.strokeStyle = "#fff"; g.lineWidth = 2;
    g.strokeRect(x0, y0, L * top.s, Wd * top.s);
    g.lineWidth = 1;
    g.beginPath(); g.moveTo(...T(-L / 2, 0)); g.lineTo(...T(L / 2, 0)); g.stroke();
    g.strokeStyle = "#ddd"; g.lineWidth = 3;
    g.beginPath(); g.moveTo(...T(0, -Wd / 2 - tab.net_overhang_m)); g.lineTo(...T(0, Wd / 2 + tab.net_overhang_m)); g.stroke();
    // Table, side: floor, slab, legs, net.
    g.strokeStyle = "#b9bec7"; g.lineWidth = 1;
    g.beginPath(); g.moveTo(...S(-3.3, 0)); g.lineTo(...S(3.3, 0)); g.stroke();
    g.fillStyle = "#1b4f72";
    [x0, y0] = S(-L / 2, Z);
    g.fillRect(x0, y0, L * side.s, 0.03 * side.s);
    g.fillStyle = "#555";
    for (const lx of [-L / 2 + 0.2, L / 2 - 0.2]) { const [a, b] = S(lx, Z); g.fillRect(a - 2, b, 4, Z * side.s); }
    g.strokeStyle = "#888"; g.lineWidth = 3;
    g.beginPath(); g.moveTo(...S(0, Z)); g.lineTo(...S(0, Z + tab.net_height_m)); g.stroke();
    // Humanoids: a segment from each link to its parent, in both views.
    const body = (arr, color) => {
      const base = k * this.links * 3;
      const at = (i) => [arr[base + 3 * i] / 1000, arr[base + 3 * i + 1] / 1000, arr[base + 3 * i + 2] / 1000];
      g.strokeStyle = color; g.fillStyle = color; g.lineWidth = 3; g.lineCap = "round";
      this.t.parents.forEach((p, i) => {
        if (p === null || p === undefined) return;
        const [a, b] = [at(i), at(p)];
        g.beginPath(); g.moveTo(...T(a[0], a[1])); g.lineTo(...T(b[0], b[1])); g.stroke();
        g.beginPath(); g.moveTo(...S(a[0], a[2])); g.lineTo(...S(b[0], b[2])); g.stroke();
      });
      // The paddle: the last link of the chain whose name says so, drawn larger.
      const paddle = this.t.link_names.findIndex((n) => /paddle|racket|blade/i.test(n));
      if (paddle >= 0) {
        const p = at(paddle);
        g.beginPath(); g.arc(...T(p[0], p[1]), 6, 0, 7); g.fill();
        g.beginPath(); g.arc(...S(p[0], p[2]), 6, 0, 7); g.fill();
      }
    };
    body(this.t.a_mm, "#d1495b");
    body(this.t.b_mm, "#2e86ab");
    // The ball and its trail (the last 12 frames, fading).
    const ball = (i) => [this.t.ball_mm[3 * i] / 1000, this.t.ball_mm[3 * i + 1] / 1000, this.t.ball_mm[3 * i + 2] / 1000];
    for (let j = Math.max(0, k - 12); j <= k; j++) {
      const p = ball(j), a = 0.15 + 0.85 * (1 - (k - j) / 13);
      g.fillStyle = `rgba(242, 142, 43, ${a.toFixed(2)})`;
      const r = j === k ? 5 : 2.5;
      g.beginPath(); g.arc(...T(p[0], p[1]), r, 0, 7); g.fill();
      g.beginPath(); g.arc(...S(p[0], p[2]), r, 0, 7); g.fill();
    }
  }
}

// ------------------------------------------------------------------ evaluations, promotions

function rateText(r) {
  const p = (x) => (100 * x).toFixed(1);
  return h("span", { title: r.metric }, fmt.pct(r.rate), " ", h("span", { class: "muted" }, `[${p(r.lo95)}, ${p(r.hi95)}]`));
}

async function renderEvaluations(view) {
  await loadNames();
  const r = await api("/api/evaluations?page_size=200");
  const rate = (e, m) => { const x = (e.rates || []).find((q) => q.metric === m); return x ? rateText(x) : "–"; };
  const rows = r.evaluations.map((e) => h("tr", { "data-evaluation": e.evaluation_id },
    h("td", {}, playerLink(e.player_id, e.version)),
    h("td", {}, e.condition),
    h("td", { class: "num" }, e.serves),
    h("td", {}, badge(e.status)),
    h("td", { class: "num" }, `${e.jobs_done}/${e.jobs_total}`),
    h("td", {}, rate(e, "valid_return")),
    h("td", {}, rate(e, "contact")),
    h("td", {}, rate(e, "net_clearance")),
    h("td", { class: "num" }, e.landing_error_m ? fmt.n(e.landing_error_m, 2) + " m" : "–"),
    h("td", {}, fmt.ago(e.created_ms))));
  view.replaceChildren(
    h("h2", {}, "Evaluations"),
    h("p", { class: "muted" }, "Frozen versions against the serve machine on held-out seeds; Wilson 95 % intervals."),
    panel(rows.length ? table([["player"], ["condition"], ["serves", "num"], ["status"], ["jobs", "num"], ["valid return"], ["contact"], ["over the net"], ["landing error", "num"], ["started"]], rows, { id: "evaluations" })
      : h("p", { class: "muted" }, "No evaluations yet (league eval, or the Evaluate RPC, starts one).")));
}

function drawTrace(canvas, tr) {
  const w = 260, ht = 70, dpr = window.devicePixelRatio || 1;
  canvas.width = w * dpr; canvas.height = ht * dpr;
  const g = canvas.getContext("2d"); g.scale(dpr, dpr);
  const ys = [tr.llr_lower, tr.llr_upper, ...tr.llr];
  const [y0, y1] = [Math.min(...ys) - 0.2, Math.max(...ys) + 0.2];
  const n = Math.max(tr.llr.length, 2);
  const X = (i) => 4 + (w - 8) * i / (n - 1), Y = (y) => ht - 4 - (ht - 8) * (y - y0) / (y1 - y0);
  g.strokeStyle = "#2a9d5b"; g.setLineDash([3, 3]);
  g.beginPath(); g.moveTo(0, Y(tr.llr_upper)); g.lineTo(w, Y(tr.llr_upper)); g.stroke();
  g.strokeStyle = "#c0392b";
  g.beginPath(); g.moveTo(0, Y(tr.llr_lower)); g.lineTo(w, Y(tr.llr_lower)); g.stroke();
  g.setLineDash([]); g.strokeStyle = "#1f6feb"; g.lineWidth = 2;
  g.beginPath();
  tr.llr.forEach((v, i) => (i ? g.lineTo(X(i), Y(v)) : g.moveTo(X(i), Y(v))));
  g.stroke();
}

async function renderPromotions(view) {
  await loadNames();
  const r = await api("/api/promotions?page_size=200");
  const rows = r.promotions.map((p) => {
    const canvas = h("canvas", { class: "trace", title: "LLR after each pair; dashed: the bounds" });
    api("/api/promotions/" + encodeURIComponent(p.promotion_id) + "/trace").then((tr) => drawTrace(canvas, tr)).catch(() => {});
    return h("tr", { "data-promotion": p.promotion_id },
      h("td", {}, playerLink(p.player_id)),
      h("td", { class: "num" }, `v${p.candidate_version} vs v${p.incumbent_version}`),
      h("td", {}, badge(p.status)),
      h("td", { class: "num" }, `${fmt.n(p.llr, 2)} in [${fmt.n(p.llr_lower, 2)}, ${fmt.n(p.llr_upper, 2)}]`),
      h("td", { class: "num" }, `${p.pairs}/${p.pairs_max}`),
      h("td", {}, (p.pentanomial || []).join(" · ")),
      h("td", { class: "num" }, `${fmt.n(p.elo0)} / ${fmt.n(p.elo1)}`),
      h("td", {}, canvas));
  });
  view.replaceChildren(
    h("h2", {}, "Promotions"),
    h("p", { class: "muted" }, "Published versions tested against the followed one by GSPRT on paired matches (pentanomial: pairs the candidate scored 0, ½, 1, 1½, 2)."),
    panel(rows.length ? table([["player"], ["candidate", "num"], ["status"], ["LLR", "num"], ["pairs", "num"], ["pentanomial"], ["elo0 / elo1", "num"], ["LLR trace"]], rows, { id: "promotions" })
      : h("p", { class: "muted" }, "No promotion tests yet (a learner's published version starts one).")));
}

async function renderWorkers(view) {
  await loadNames();
  const r = await api("/api/workers");
  const workers = r.workers.map((w) => h("tr", {},
    h("td", {}, w.worker_id), h("td", {}, w.hostname), h("td", { class: "num" }, w.cores),
    h("td", {}, w.arena_version), h("td", {}, fmt.ago(w.last_seen_ms)), h("td", {}, badge(w.gone ? "gone" : "alive"))));
  const learners = r.learners.map((l) => h("tr", {},
    h("td", {}, playerLink(l.player_id)), h("td", {}, l.learner_id), h("td", {}, l.subscribed ? "streaming" : "attached"),
    h("td", { class: "num" }, `${l.queued_chunks}/${l.queue_chunks}`)));
  view.replaceChildren(
    h("h2", {}, "Workers"),
    panel(workers.length ? table([["worker"], ["host"], ["cores", "num"], ["arena"], ["last seen"], ["state"]], workers, { id: "workers" }) : h("p", { class: "muted" }, "No worker has registered.")),
    h("h2", {}, "Learners"),
    panel(learners.length ? table([["player"], ["learner"], ["state"], ["queue", "num"]], learners, { id: "learners" }) : h("p", { class: "muted" }, "No learner is attached.")));
}

// ------------------------------------------------------------------ routing and live updates

let refreshTimer = null;
let routeName = "";

async function route() {
  const view = document.getElementById("view");
  const hash = location.hash.replace(/^#/, "") || "/";
  const [path, qs] = hash.split("?");
  const query = new URLSearchParams(qs || "");
  const parts = path.split("/").filter(Boolean).map(decodeURIComponent);
  routeName = parts[0] || "leaderboard";
  for (const a of document.querySelectorAll("header nav a")) {
    a.classList.toggle("active", a.dataset.nav === (routeName === "players" ? "leaderboard" : routeName));
  }
  if (currentReplay && !(routeName === "matches" && parts[1])) { currentReplay.stop(); currentReplay = null; }
  try {
    if (routeName === "leaderboard") await renderLeaderboard(view);
    else if (routeName === "players" && parts[1]) await renderPlayer(view, parts[1]);
    else if (routeName === "matches" && parts[1]) await renderMatch(view, parts[1]);
    else if (routeName === "matches") await renderMatches(view, query);
    else if (routeName === "evaluations") await renderEvaluations(view);
    else if (routeName === "promotions") await renderPromotions(view);
    else if (routeName === "workers") await renderWorkers(view);
    else view.replaceChildren(h("h2", {}, "Not found"), h("p", {}, h("a", { href: "#/" }, "Back to the leaderboard")));
  } catch (e) {
    if (!signInShown) view.replaceChildren(errorBox(e));
  }
  document.body.dataset.route = routeName;
}

// The pages a new result changes re-render at most once a second.
function scheduleRefresh() {
  if (refreshTimer) return;
  refreshTimer = setTimeout(async () => {
    refreshTimer = null;
    renderStatus();
    if (routeName === "leaderboard") await renderLeaderboard(document.getElementById("view"));
    else if (routeName === "workers") await renderWorkers(document.getElementById("view"));
  }, 1000);
}

function connectEvents() {
  const live = document.getElementById("live");
  const es = new EventSource("/api/events", { withCredentials: true });
  es.onopen = () => { live.className = "live on"; live.textContent = "live"; };
  es.onerror = () => { live.className = "live off"; live.textContent = "reconnecting"; };
  const names = ["match_finished", "rating_changed", "version_published", "evaluation_finished", "promotion_decided", "lagged"];
  for (const name of names) {
    es.addEventListener(name, (msg) => {
      const ev = JSON.parse(msg.data);
      window.leagueEvents = (window.leagueEvents || 0) + 1;
      document.body.dataset.events = String(window.leagueEvents);
      if (name !== "lagged") {
        feed.unshift(feedItem(name, ev));
        feed.length = Math.min(feed.length, 50);
        const list = document.getElementById("feed");
        if (list) list.replaceChildren(...feed);
      }
      scheduleRefresh();
    });
  }
}

window.addEventListener("hashchange", route);
renderStatus();
setInterval(renderStatus, 5000);
route();
connectEvents();
