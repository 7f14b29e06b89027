// The operator page: /ws/teleop client (docs/teleop-protocol.md), keyboard and SpaceMouse (WebHID) input
// streamed as twists at 50 Hz while active, the 3D view (viser) in an iframe.
import {
  SPACEMOUSE_VENDOR_IDS,
  emptySpaceMouseState,
  isZeroTwist,
  parseSpaceMouseReport,
  spaceMouseTwist,
} from "/console/static/spacemouse.js";

const SEND_PERIOD_MS = 20; // 50 Hz, well inside the 0.2 s twist expiry
const SPEED_FRACTION = 0.5; // of the server's caps, for keys and full SpaceMouse deflection
const $ = (id) => document.getElementById(id);

const ui = {
  ws: null,
  welcome: null,
  lastState: null,
  twistsSent: 0,
  keys: new Set(),
  mouse: emptySpaceMouseState(),
  errors: [],
};
window.operatorConsole = ui; // read by the browser tests and handy in the devtools

const KEY_AXES = {
  KeyD: [0, +1], KeyA: [0, -1], KeyW: [1, +1], KeyS: [1, -1], KeyR: [2, +1], KeyF: [2, -1],
  ArrowUp: [3, +1], ArrowDown: [3, -1], KeyQ: [4, +1], KeyE: [4, -1], ArrowLeft: [5, +1], ArrowRight: [5, -1],
};

function caps() {
  const w = ui.welcome || {};
  return {
    maxLinear: SPEED_FRACTION * (w.max_linear_speed ?? 0.05),
    maxAngular: SPEED_FRACTION * (w.max_angular_speed ?? 0.3),
  };
}

function keyboardTwist() {
  const { maxLinear, maxAngular } = caps();
  const v = [0, 0, 0, 0, 0, 0];
  for (const code of ui.keys) {
    const a = KEY_AXES[code];
    if (a) v[a[0]] += a[1];
  }
  return {
    linear: v.slice(0, 3).map((x) => Math.sign(x) * maxLinear),
    angular: v.slice(3).map((x) => Math.sign(x) * maxAngular),
  };
}

function currentTwist() {
  const k = keyboardTwist();
  const m = spaceMouseTwist(ui.mouse, caps());
  const add = (a, b) => a.map((x, i) => x + b[i]);
  return { linear: add(k.linear, m.linear), angular: add(k.angular, m.angular) };
}

function send(msg) {
  if (ui.ws && ui.ws.readyState === WebSocket.OPEN) ui.ws.send(JSON.stringify(msg));
}

let streaming = false;
setInterval(() => {
  if (!ui.welcome || ui.welcome.role !== "operator") return;
  const t = currentTwist();
  if (isZeroTwist(t)) {
    if (streaming) send({ type: "twist", linear: [0, 0, 0], angular: [0, 0, 0] }); // stop now, not in 0.2 s
    streaming = false;
    $("input").textContent = "idle";
    return;
  }
  streaming = true;
  send({ type: "twist", linear: t.linear, angular: t.angular });
  ui.twistsSent += 1;
  $("input").textContent = "streaming";
}, SEND_PERIOD_MS);

function showError(text) {
  ui.errors.push(text);
  $("errors").textContent = text;
}

function fmt(x) {
  return x === null || x === undefined ? "—" : Number(x).toFixed(2);
}

function showState(s) {
  ui.lastState = s;
  $("held").textContent = s.held ? "HELD" : "running";
  $("held").className = "badge " + (s.held ? "bad" : "ok");
  $("active").textContent = s.active ?? "—";
  $("phase").textContent = s.transfer?.phase ?? "none";
  $("reason").textContent = s.reason ? "hold: " + s.reason : "";
  const scale = s.operator_speed_scale ?? 1.0;
  $("speed").textContent = scale < 1.0 ? `slowed to ${Math.round(100 * scale)} %` : "full speed";
  $("speed").className = "badge " + (scale < 1.0 ? "warn" : "ok");
  $("object").textContent = s.object.position.map((v) => v.toFixed(3)).join(", ") + " m";
  const rows = s.robots.map(
    (r) => `<tr><td>${r.id}${r.id === s.active ? " ★" : ""}</td><td>${fmt(r.RJ)}</td><td>${fmt(r.Phi)}</td>` +
      `<td>${fmt(r.CR)}</td><td>${fmt(r.Reval)}</td><td>${fmt(r.Q)}</td></tr>`,
  );
  document.querySelector("#indices tbody").innerHTML = rows.join("");
}

function connect(token) {
  if (ui.ws) ui.ws.close();
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws/teleop`);
  ui.ws = ws;
  $("link").textContent = "connecting";
  $("link").className = "badge warn";
  ws.onopen = () => {
    ws.send(JSON.stringify({ type: "hello", role: token ? "operator" : "observer", token: token || null }));
  };
  ws.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    if (msg.type === "welcome") {
      ui.welcome = msg;
      $("link").textContent = "online";
      $("link").className = "badge ok";
      $("role").textContent = msg.role;
    } else if (msg.type === "state") {
      showState(msg);
    } else if (msg.type === "error") {
      showError(`${msg.code}: ${msg.message}`);
    }
  };
  ws.onclose = () => {
    ui.welcome = null;
    $("link").textContent = "offline";
    $("link").className = "badge bad";
    $("role").textContent = "—";
  };
}

async function showViewer() {
  try {
    const info = await (await fetch("/console/info")).json();
    if (info.viewer_port) {
      const frame = $("view");
      frame.src = `${location.protocol}//${location.hostname}:${info.viewer_port}/`;
      frame.hidden = false;
      $("noview").style.display = "none";
    }
  } catch (e) {
    showError("cannot ask where the 3D view is: " + e);
  }
}

async function connectSpaceMouse() {
  if (!("hid" in navigator)) {
    showError("this browser has no WebHID (use Chromium over localhost or https); the keyboard still works");
    return;
  }
  const devices = await navigator.hid.requestDevice({ filters: SPACEMOUSE_VENDOR_IDS.map((v) => ({ vendorId: v })) });
  if (!devices.length) return;
  const dev = devices[0];
  if (!dev.opened) await dev.open();
  $("hid").textContent = dev.productName || "SpaceMouse";
  $("hid").className = "badge ok";
  dev.addEventListener("inputreport", (ev) => {
    ui.mouse = parseSpaceMouseReport(ev.reportId, ev.data, ui.mouse);
  });
  navigator.hid.addEventListener("disconnect", (ev) => {
    if (ev.device === dev) {
      ui.mouse = emptySpaceMouseState(); // no stale deflection: the stream stops, the twist expires
      $("hid").textContent = "disconnected";
      $("hid").className = "badge bad";
    }
  });
}

document.addEventListener("keydown", (ev) => {
  if (ev.target instanceof HTMLInputElement) return;
  if (ev.code === "Space") {
    send({ type: "hold" });
    ev.preventDefault();
  } else if (ev.code === "Enter") {
    send({ type: "resume" });
    ev.preventDefault();
  } else if (KEY_AXES[ev.code]) {
    ui.keys.add(ev.code);
    ev.preventDefault();
  }
});
document.addEventListener("keyup", (ev) => ui.keys.delete(ev.code));
window.addEventListener("blur", () => ui.keys.clear()); // a key released elsewhere must not keep streaming

$("hold").onclick = () => send({ type: "hold" });
$("resume").onclick = () => send({ type: "resume" });
$("connect").onclick = () => connect($("token").value);
$("spacemouse").onclick = () => connectSpaceMouse().catch((e) => showError("SpaceMouse: " + e));

const urlToken = new URLSearchParams(location.search).get("token");
if (urlToken) {
  $("token").value = urlToken;
  history.replaceState(null, "", location.pathname); // keep the token out of the address bar and history
}
connect(urlToken || "");
showViewer();
