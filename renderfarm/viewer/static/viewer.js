// render-anim view: the page of one render job (or check report). Everything it shows comes from
// the server (renderfarm/viewer/server.py): /api/job once, images by URL, commands from /api/command
// (the server's render_command is the one exact form; the page never builds a command itself).
"use strict";

const $ = (id) => document.getElementById(id);
const state = {
  job: null, frames: [], index: 0, selected: new Set(), anchor: null,
  timer: null, exposure: 0, images: new Map(), thumbsLoaded: 0,
};
const PREFETCH = 8;  // frames loaded ahead of the one shown while playing
// How often the page asks whether the job changed (a render still running, a frame re-rendered).
const REFRESH_MS = 2000;

function fileUrl(route, frame) {
  // The recorded fingerprint names the frame's version: a re-rendered frame is a new URL, never
  // the browser's cached picture of the old one.
  const version = frame.fingerprint ? `?v=${frame.fingerprint}` : "";
  return `/${route}/${frame.file.split("/").map(encodeURIComponent).join("/")}${version}`;
}

function showError(text) {
  const p = $("error");
  p.textContent = text;
  p.hidden = !text;
}

async function getJson(url) {
  const response = await fetch(url, { cache: "no-store" });
  const data = await response.json();
  if (!response.ok) throw new Error(data.error || response.statusText);
  return data;
}

// ---------------------------------------------------------------- the player

function frameImage(i) {
  // The frame at the current exposure, from the cache (loading it if need be), or null for a gap.
  const frame = state.frames[i];
  if (!frame || !frame.hasFile) return null;
  const key = `${i}@${state.exposure}`;
  let img = state.images.get(key);
  if (!img) {
    img = new Image();
    const url = fileUrl("frame", frame);
    img.src = `${url}${url.includes("?") ? "&" : "?"}exposure=${state.exposure}`;
    img.onerror = () => { img.failed = true; };
    state.images.set(key, img);
  }
  return img;
}

function show(i) {
  const n = state.frames.length;
  if (!n) return;
  state.index = ((i % n) + n) % n;
  const frame = state.frames[state.index];
  const img = frameImage(state.index);
  const gap = $("gap");
  if (img) {
    $("frame-img").src = img.src;
    gap.hidden = true;
  } else {
    gap.textContent = `frame ${frame.label}: ${frame.state === "never" ? "never rendered" : frame.state}`;
    gap.hidden = false;
  }
  $("scrub").value = String(state.index);
  $("frame-label").textContent = `frame ${frame.label} (${state.index + 1} of ${n})`;
  document.body.dataset.frame = String(state.index);
  for (const cell of document.querySelectorAll(".cell.current")) cell.classList.remove("current");
  const cell = document.querySelector(`.cell[data-index="${state.index}"]`);
  if (cell) cell.classList.add("current");
  showProvenance(frame);
}

function tick() {
  // Advance only once the next frame has loaded: a slow frame holds the picture rather than
  // skipping it, so every frame of the sequence is seen (the fps is the pace when it can keep up).
  const next = (state.index + 1) % state.frames.length;
  const img = frameImage(next);
  if (img && !img.complete && !img.failed) return;
  show(next);
  for (let k = 1; k <= PREFETCH; k++) frameImage((next + k) % state.frames.length);
}

function setPlaying(on) {
  clearInterval(state.timer);
  state.timer = null;
  if (on && state.frames.length > 1) state.timer = setInterval(tick, 1000 / state.job.fps);
  $("play").innerHTML = state.timer ? "&#10074;&#10074; pause" : "&#9654; play";
  document.body.dataset.playing = state.timer ? "1" : "0";
}

function showProvenance(frame) {
  const job = state.job;
  // "done" is current only where a job file gave settings to compare with (renderfarm.farm.status).
  const done = job.job && !job.problems.length ? "yes" : "unknown (see the notes above)";
  const current = { done, stale: "no: the scene or a setting changed since" }[frame.state]
    || (frame.state === "failed" ? "no (failed)" : "no file");
  const rows = [
    ["frame", frame.label], ["file", frame.file], ["status", frame.state], ["current", current],
    ["seconds", frame.seconds == null ? "" : frame.seconds.toFixed(2)], ["spp", frame.spp ?? ""],
    ["seed", frame.seed ?? ""], ["variant", job.variant ?? "unknown (not checked)"],
  ];
  if (frame.error) rows.push(["error", frame.error]);
  const table = $("provenance");
  table.replaceChildren();
  addRows(table, rows);
  // What the file itself records (its variant even without a job file), when not playing: a
  // request per frame shown at 24 fps would only compete with the frames.
  if (frame.hasFile && !state.timer) {
    const shown = state.index;
    getJson(fileUrl("api/frame", frame)).then((header) => {
      if (state.index !== shown) return;
      const extra = [["size", header.size], ["view", header.view], ["integrator", header.integrator],
        ["samples taken", header.spp_taken], ["recorded variant", header.variant],
        ["versions", `render-anim ${header.render_anim_version}, mitsuba ${header.mitsuba_version}`]];
      addRows(table, extra.filter(([, v]) => v !== undefined));
    }, () => {});
  }
}

function addRows(table, rows) {
  for (const [name, value] of rows) {
    const tr = table.insertRow();
    tr.insertCell().textContent = name;
    const td = tr.insertCell();
    td.textContent = String(value);
    if (name === "error") td.className = "error";
    tr.dataset.field = name;
  }
}

// ---------------------------------------------------------------- selection and the command

async function copyText(text) {
  try {
    await navigator.clipboard.writeText(text);
  } catch (err) {
    // No clipboard permission (an old browser, a page not focused): the selection trick.
    const area = document.createElement("textarea");
    area.value = text;
    document.body.appendChild(area);
    area.select();
    const ok = document.execCommand("copy");
    area.remove();
    if (!ok) throw err;
  }
}

async function updateCommand(copy = true) {
  for (const cell of document.querySelectorAll(".cell")) {
    cell.classList.toggle("selected", state.selected.has(Number(cell.dataset.index)));
  }
  const chosen = [...state.selected].sort((a, b) => a - b).map((i) => state.frames[i]);
  const command = $("command");
  // While a render holds the folder a command into it is refused: offered for after it ends.
  const busy = state.job.running ? " once the running render ends" : "";
  if (!chosen.length) {
    $("selection-label").textContent = "no frames selected";
    command.textContent = state.job.finish_command ? `# finishes the job${busy}:\n${state.job.finish_command}` : "";
    command.dataset.frames = "";
    $("copied").textContent = "";
    return;
  }
  const label = $("selection-label");
  label.textContent = `${chosen.length} frame(s) selected: re-render them${busy} with`;
  // String(number) is the shortest form that reads back as the same double, as Python's repr.
  const values = chosen.map((f) => String(f.frame)).join(",");
  try {
    const data = await getJson(`/api/command?frames=${encodeURIComponent(values)}`);
    // A run skips done and current frames: the server's command then has --force, and says so here.
    if (data.force) {
      const part = data.current === chosen.length ? (chosen.length === 1 ? "done and current" : "all done and current")
        : `${data.current} of them done and current`;
      label.textContent = `${chosen.length} frame(s) selected (${part}, which a run skips unless --force): `
        + `re-render them${busy} with`;
    }
    command.textContent = data.command;
    command.dataset.frames = values;
    if (!copy) return;
    await copyText(data.command).then(() => { $("copied").textContent = "copied to the clipboard"; },
      () => { $("copied").textContent = "(select and copy it: no clipboard access)"; });
  } catch (err) {
    command.textContent = "";
    showError(`the command: ${err.message}`);
  }
}

function onCellClick(event) {
  const i = Number(event.currentTarget.dataset.index);
  if (event.shiftKey && state.anchor !== null) {
    const [a, b] = [Math.min(state.anchor, i), Math.max(state.anchor, i)];
    if (!(event.ctrlKey || event.metaKey)) state.selected.clear();
    for (let k = a; k <= b; k++) state.selected.add(k);
  } else if (event.ctrlKey || event.metaKey) {
    if (state.selected.has(i)) state.selected.delete(i); else state.selected.add(i);
    state.anchor = i;
  } else {
    state.selected = new Set([i]);
    state.anchor = i;
  }
  setPlaying(false);
  show(i);
  updateCommand();
}

// ---------------------------------------------------------------- the contact sheet

function buildSheet() {
  const sheet = $("sheet");
  sheet.replaceChildren();
  state.frames.forEach((frame, i) => {
    const cell = document.createElement("figure");
    cell.className = `cell ${frame.state}`;
    cell.dataset.index = String(i);
    cell.dataset.state = frame.state;
    cell.title = frame.error ? `${frame.label}: ${frame.error}` : `${frame.label}: ${frame.state}`;
    if (frame.hasFile) {
      const img = document.createElement("img");
      img.loading = "lazy";
      img.alt = `frame ${frame.label}`;
      img.onload = () => { document.body.dataset.thumbs = String(++state.thumbsLoaded); };
      img.onerror = () => { img.replaceWith(placeholder("unreadable")); };
      img.src = fileUrl("thumb", frame);
      cell.appendChild(img);
    } else {
      cell.appendChild(placeholder(frame.state === "never" ? "never rendered" : frame.state));
    }
    const caption = document.createElement("figcaption");
    caption.textContent = frame.state === "done" ? frame.label : `${frame.label} ${frame.state}`;
    cell.appendChild(caption);
    cell.addEventListener("click", onCellClick);
    sheet.appendChild(cell);
  });
}

function placeholder(text) {
  const div = document.createElement("div");
  div.className = "placeholder";
  div.textContent = text;
  return div;
}

// ---------------------------------------------------------------- the two kinds of folder

function showReport(url, title, back) {
  $("job").hidden = true;
  $("report").hidden = false;
  $("sheet-link").hidden = true;
  $("title").textContent = title;
  document.title = title;
  $("report-frame").src = url;
  $("report-open").href = url;
  $("report-back").hidden = !back;
}

function runningText(running) {
  // "a render is running (pid N, since TIME)": the render holding the folder (renderfarm.farm.folderlock).
  const facts = [];
  if (running.pid != null) facts.push(`pid ${running.pid}`);
  if (running.since) facts.push(`since ${new Date(running.since).toLocaleString()}`);
  return `a render is running${facts.length ? ` (${facts.join(", ")})` : ""}: frames not done yet may be rendering now`;
}

function showJob(job, index = 0, refreshed = false) {
  const counts = Object.entries(job.counts).filter(([, n]) => n).map(([s, n]) => `${n} ${s}`).join(", ");
  $("title").textContent = `${job.name}: ${job.scene ? job.scene.split("/").pop() : "unknown scene"}`;
  document.title = `render-anim view: ${job.name}`;
  $("summary").textContent = `${job.total} frame(s): ${counts || "none"}`;
  $("fps").textContent = `${job.fps} fps`;
  $("running").textContent = job.running ? runningText(job.running) : "";
  $("running").hidden = !job.running;
  document.body.dataset.running = job.running ? "1" : "0";
  const problems = $("problems");
  problems.replaceChildren(...job.problems.map((p) => Object.assign(document.createElement("li"), { textContent: p })));
  problems.hidden = !job.problems.length;
  const reports = $("reports");
  reports.replaceChildren(...job.reports.map((r) => Object.assign(document.createElement("a"), {
    href: `/?report=${encodeURIComponent(r.name)}`, textContent: `check report ${r.name}`, title: r.title,
  })));
  state.frames = job.frames.map((f) => ({ ...f, hasFile: f.has_file }));
  state.selected = new Set([...state.selected].filter((i) => i < state.frames.length));
  $("scrub").max = String(Math.max(0, state.frames.length - 1));
  $("job").hidden = false;
  buildSheet();
  if (state.frames.length) show(Math.min(index, state.frames.length - 1));
  updateCommand(!refreshed);  // a refresh does not copy to the clipboard behind the user's back
}

function jobKey(job) {
  return JSON.stringify([job.frames.map((f) => [f.file, f.state, f.fingerprint]), job.fps, job.problems, job.running]);
}

async function refresh() {
  // The job as the folder says now: redrawn only when a frame's state or version changed (a
  // render still running, a frame re-rendered), keeping the frame shown and the selection.
  if (!state.job || document.hidden) return;
  let job;
  try {
    job = await getJson("/api/job");
  } catch (err) {
    return;  // the folder is being written, or the server is gone: the next try says
  }
  if (jobKey(job) === jobKey(state.job)) return;
  state.job = job;
  state.images.clear();
  state.thumbsLoaded = 0;
  showJob(job, state.index, true);
  if (state.timer) setPlaying(true);  // the new frame count
  document.body.dataset.refreshed = String(Number(document.body.dataset.refreshed || 0) + 1);
}

async function main() {
  $("frame-img").addEventListener("load", (e) => {
    // The stage takes the frames' shape (a 16:9 render is not letterboxed into a square).
    $("stage").style.aspectRatio = `${e.target.naturalWidth} / ${e.target.naturalHeight}`;
  });
  $("play").addEventListener("click", () => setPlaying(!state.timer));
  $("scrub").addEventListener("input", (e) => { setPlaying(false); show(Number(e.target.value)); });
  $("exposure").addEventListener("input", (e) => {
    state.exposure = Number(e.target.value);
    $("exposure-value").textContent = String(state.exposure);
    state.images.clear();
    show(state.index);
  });
  $("select-bad").addEventListener("click", () => {
    state.selected = new Set(state.frames.map((f, i) => (f.state === "done" ? -1 : i)).filter((i) => i >= 0));
    updateCommand();
  });
  $("clear").addEventListener("click", () => { state.selected.clear(); updateCommand(); });
  $("copy").addEventListener("click", () => copyText($("command").textContent)
    .then(() => { $("copied").textContent = "copied to the clipboard"; }, (e) => showError(`copy: ${e.message}`)));
  document.addEventListener("keydown", (e) => {
    if (!state.job || e.target.tagName === "INPUT") return;
    if (e.key === " ") { e.preventDefault(); setPlaying(!state.timer); }
    else if (e.key === "ArrowRight") { setPlaying(false); show(state.index + 1); }
    else if (e.key === "ArrowLeft") { setPlaying(false); show(state.index - 1); }
  });
  try {
    const job = await getJson("/api/job");
    const report = new URLSearchParams(location.search).get("report");
    if (job.kind === "report") {
      showReport("/report/index.html", job.title, false);
    } else if (report) {
      const found = job.reports.find((r) => r.name === report);
      if (!found) throw new Error(`no check report ${report} beside this job`);
      showReport(`/reports/${encodeURIComponent(report)}/index.html`, found.title, true);
    } else {
      state.job = job;
      showJob(job);
      setInterval(refresh, REFRESH_MS);
    }
    document.body.dataset.ready = job.kind;
  } catch (err) {
    showError(`cannot load the folder: ${err.message}`);
    document.body.dataset.ready = "error";
  }
}

main();
