// jvtrack AR viewer: the operating table, its four fiducials, a virtual arm and the tracked
// scalpel (LED holder, handle, blade, tip trace), fed by the pose stream at ./ws.
//
// Frames: messages and the scene are in the table frame (mm). The `table` group maps it to
// three's world (metres, Y up, as WebXR): world Y is the scene's `up`, world X the direction
// from the top-left to the top-right fiducial, and the table's center sits at the origin of
// `stage`, which the AR session places in the room.
//
// For tests the page exposes window.jvtrackViewer: status ('connecting', 'connected',
// 'refused', 'disconnected', 'error'), poses (count received), frame, ok, reason, lastTip
// (the tip received last, mm), scalpelPosition (where the drawn tip is, mm, table frame),
// scalpelWorld (the same point in three's world, metres), traceLength, renderedFrames, webgl,
// sceneLoaded, xr.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { ARButton } from 'three/addons/webxr/ARButton.js';

const MM = 0.001;  // metres per table unit
const TRACE_POINTS = 3000;
const BLADE_MM = 25;
const HOLDER_TO_TIP_MM = 120;  // only used for a pose without LEDs

const state = {
  status: 'connecting', poses: 0, frame: null, ok: null, reason: null, lastTip: null,
  scalpelPosition: null, scalpelWorld: null, traceLength: 0, renderedFrames: 0, webgl: false, sceneLoaded: false,
  xr: false, error: null,
};
window.jvtrackViewer = state;

const statusEl = document.getElementById('status');
const poseEl = document.getElementById('pose');

function setStatus(name, text) {
  state.status = name;
  statusEl.dataset.state = name;
  statusEl.textContent = text;
}

// ---- renderer, camera, lights ----
let renderer;
try {
  renderer = new THREE.WebGLRenderer({ antialias: true, alpha: true });
} catch (e) {
  setStatus('error', 'WebGL is not available in this browser: ' + e.message);
  throw e;
}
state.webgl = renderer.getContext() !== null;
renderer.setPixelRatio(window.devicePixelRatio);
renderer.setSize(window.innerWidth, window.innerHeight);
renderer.xr.enabled = true;
document.body.appendChild(renderer.domElement);

const scene = new THREE.Scene();
const background = new THREE.Color(0x202428);
scene.background = background;
const camera = new THREE.PerspectiveCamera(45, window.innerWidth / window.innerHeight, 0.01, 20);
camera.position.set(0.0, 0.55, 0.55);
const controls = new OrbitControls(camera, renderer.domElement);
controls.target.set(0, 0, 0);
controls.update();
scene.add(new THREE.HemisphereLight(0xffffff, 0x404040, 2.0));
const sun = new THREE.DirectionalLight(0xffffff, 1.5);
sun.position.set(0.4, 1.0, 0.3);
scene.add(sun);

const stage = new THREE.Group();  // placed in the room by the AR session
scene.add(stage);
const table = new THREE.Group();  // children in table coordinates, mm
table.matrixAutoUpdate = false;
stage.add(table);
const sceneObjects = new THREE.Group();  // table top, markers, axes, arm: rebuilt per hello
table.add(sceneObjects);

// ---- small geometry helpers (table coordinates) ----
const v3 = (a) => new THREE.Vector3(a[0], a[1], a[2]);
const Y = new THREE.Vector3(0, 1, 0);

function placeAlong(mesh, from, to) {
  // mesh built along +Y with unit length, centered: stretch it from `from` to `to`
  const d = new THREE.Vector3().subVectors(to, from);
  const length = Math.max(d.length(), 1e-6);
  mesh.position.copy(from).addScaledVector(d, 0.5);
  mesh.quaternion.setFromUnitVectors(Y, d.divideScalar(length));
  mesh.scale.set(1, length, 1);
}

function planeBasis(sceneDef) {
  // a: table X in the plane, b: in-plane perpendicular, u: up (all unit, table coordinates)
  const u = v3(sceneDef.up).normalize();
  const f = sceneDef.fiducials.map(v3);
  const a = new THREE.Vector3().subVectors(f[1], f[0]);
  a.addScaledVector(u, -a.dot(u)).normalize();
  const b = new THREE.Vector3().crossVectors(u, a);
  return { a, b, u, f };
}

function buildScene(sceneDef) {
  const { a, b, u, f } = planeBasis(sceneDef);
  const center = f.reduce((s, p) => s.add(p), new THREE.Vector3()).divideScalar(f.length);
  // table -> world: rows of the rotation are a, u, a x u (world X, Y, Z in table coordinates)
  const w = new THREE.Vector3().crossVectors(a, u);
  const R = new THREE.Matrix4().set(
    a.x, a.y, a.z, 0, u.x, u.y, u.z, 0, w.x, w.y, w.z, 0, 0, 0, 0, 1);
  const t = center.clone().applyMatrix4(R).multiplyScalar(-MM);
  table.matrix.copy(R).premultiply(new THREE.Matrix4().makeScale(MM, MM, MM))
    .setPosition(t);
  table.matrixWorldNeedsUpdate = true;

  sceneObjects.clear();
  const inPlane = new THREE.Matrix4().makeBasis(a, b, u);
  const q = new THREE.Quaternion().setFromRotationMatrix(inPlane);
  // table top: the fiducials' extent plus a margin, 20 mm thick, its top face at the markers
  let aMin = Infinity, aMax = -Infinity, bMin = Infinity, bMax = -Infinity;
  for (const p of f) {
    const d = new THREE.Vector3().subVectors(p, f[0]);
    aMin = Math.min(aMin, d.dot(a)); aMax = Math.max(aMax, d.dot(a));
    bMin = Math.min(bMin, d.dot(b)); bMax = Math.max(bMax, d.dot(b));
  }
  const margin = 2 * sceneDef.marker_size, thick = 20;
  const top = new THREE.Mesh(new THREE.BoxGeometry(1, 1, 1),
    new THREE.MeshStandardMaterial({ color: 0x5b6b73, roughness: 0.9 }));
  top.position.copy(f[0]).addScaledVector(a, (aMin + aMax) / 2)
    .addScaledVector(b, (bMin + bMax) / 2).addScaledVector(u, -thick / 2 - 0.5);
  top.quaternion.copy(q);
  top.scale.set(aMax - aMin + 2 * margin, bMax - bMin + 2 * margin, thick);
  sceneObjects.add(top);
  // markers: black squares with a white center, at the fiducial centers
  const s = sceneDef.marker_size;
  const black = new THREE.MeshBasicMaterial({ color: 0x000000 });
  const white = new THREE.MeshBasicMaterial({ color: 0xffffff });
  for (const p of f) {
    for (const [size, mat, lift] of [[s, black, 0.2], [s * 0.45, white, 0.4]]) {
      const m = new THREE.Mesh(new THREE.PlaneGeometry(size, size), mat);
      m.position.copy(p).addScaledVector(u, lift);
      m.quaternion.copy(q);
      sceneObjects.add(m);
    }
  }
  // the table frame's axes at the origin marker (X red, Y green, Z blue; 80 mm)
  for (const [axis, color] of [[[1, 0, 0], 0xff3030], [[0, 1, 0], 0x30d030],
    [[0, 0, 1], 0x3070ff]]) {
    sceneObjects.add(new THREE.ArrowHelper(v3(axis), f[0], 80, color, 14, 8));
  }
  // the virtual arm: a half-cylinder (round side up) along its axis on the table, a hand
  const arm = sceneDef.arm;
  const start = v3(arm.start), r = arm.radius;
  const along = new THREE.Vector3().subVectors(v3(arm.end), start);
  const length = along.length();
  const d = along.clone().normalize();
  const side = new THREE.Vector3().crossVectors(d, u);
  const skin = new THREE.MeshStandardMaterial({ color: 0xd9a38a, roughness: 0.7 });
  // CylinderGeometry runs along local Y; theta in [-pi/2, pi/2] is its +Z half
  const forearm = new THREE.Mesh(
    new THREE.CylinderGeometry(r, r, length, 32, 1, false, -Math.PI / 2, Math.PI), skin);
  forearm.quaternion.setFromRotationMatrix(new THREE.Matrix4().makeBasis(side, d, u));
  forearm.position.copy(start).addScaledVector(along, 0.5);
  sceneObjects.add(forearm);
  // the upper half of a sphere (local +Y), flattened: the hand
  const hand = new THREE.Mesh(
    new THREE.SphereGeometry(1, 24, 12, 0, 2 * Math.PI, 0, Math.PI / 2), skin);
  hand.quaternion.setFromRotationMatrix(new THREE.Matrix4().makeBasis(d, u, side));
  hand.position.copy(start).addScaledVector(d, length + 1.2 * r);
  hand.scale.set(1.9 * r, 0.5 * r, 1.1 * r);
  sceneObjects.add(hand);
  state.sceneLoaded = true;
}

// ---- the scalpel ----
const scalpel = new THREE.Group();
scalpel.visible = false;
table.add(scalpel);
const metal = new THREE.MeshStandardMaterial({ color: 0xb8c0c8, metalness: 0.8, roughness: 0.3,
  transparent: true });
const plastic = new THREE.MeshStandardMaterial({ color: 0x303338, roughness: 0.6,
  transparent: true });
const unitCylinder = (radius) => new THREE.CylinderGeometry(radius, radius, 1, 16);
const leds = {};
const spokes = {};
for (const [name, color] of [['red', 0xff2020], ['green', 0x20ff40], ['blue', 0x3060ff]]) {
  leds[name] = new THREE.Mesh(new THREE.SphereGeometry(5, 16, 12),
    new THREE.MeshStandardMaterial({ color, emissive: color, emissiveIntensity: 1.2 }));
  spokes[name] = new THREE.Mesh(unitCylinder(1.8), plastic);
  scalpel.add(leds[name], spokes[name]);
}
const hub = new THREE.Mesh(new THREE.SphereGeometry(5, 16, 12), plastic);
const handle = new THREE.Mesh(unitCylinder(4), metal);
const blade = new THREE.Mesh(new THREE.ConeGeometry(4, 1, 4), metal);  // along +Y, apex up
const tipMarker = new THREE.Mesh(new THREE.SphereGeometry(1.5, 12, 8),
  new THREE.MeshBasicMaterial({ color: 0xffd400 }));
scalpel.add(hub, handle, blade, tipMarker);

const tracePositions = new Float32Array(TRACE_POINTS * 3);
const traceGeometry = new THREE.BufferGeometry();
traceGeometry.setAttribute('position', new THREE.BufferAttribute(tracePositions, 3));
traceGeometry.setDrawRange(0, 0);
const trace = new THREE.Line(traceGeometry, new THREE.LineBasicMaterial({ color: 0xffd400 }));
trace.frustumCulled = false;
table.add(trace);

function addToTrace(tip) {
  let n = state.traceLength;
  if (n === TRACE_POINTS) {  // full: drop the oldest point
    tracePositions.copyWithin(0, 3);
    n -= 1;
  }
  tracePositions.set(tip, 3 * n);
  state.traceLength = n + 1;
  traceGeometry.setDrawRange(0, state.traceLength);
  traceGeometry.attributes.position.needsUpdate = true;
}

function applyPose(msg) {
  state.poses += 1;
  if (state.frame !== null && msg.frame < state.frame) {
    state.traceLength = 0;  // a replay started over
    traceGeometry.setDrawRange(0, 0);
  }
  state.frame = msg.frame;
  state.ok = msg.ok;
  state.reason = msg.reason;
  if (!msg.ok || !msg.tip || !msg.direction) {
    metal.opacity = plastic.opacity = 0.35;  // keep the last pose, faded
    poseEl.textContent = `frame ${msg.frame}: not tracked (${msg.reason})`;
    return;
  }
  metal.opacity = plastic.opacity = 1.0;
  const tip = v3(msg.tip), direction = v3(msg.direction).normalize();
  const found = ['red', 'green', 'blue'].filter((c) => msg.leds && msg.leds[c]);
  const center = new THREE.Vector3();
  if (found.length === 3) {
    for (const c of found) center.add(v3(msg.leds[c]));
    center.divideScalar(3);
  } else {
    center.copy(tip).addScaledVector(direction, -HOLDER_TO_TIP_MM);
  }
  for (const c of ['red', 'green', 'blue']) {
    const shown = found.length === 3;
    leds[c].visible = spokes[c].visible = shown;
    if (shown) {
      leds[c].position.copy(v3(msg.leds[c]));
      placeAlong(spokes[c], center, leds[c].position);
    }
  }
  hub.position.copy(center);
  const toTip = new THREE.Vector3().subVectors(tip, center);
  const bladeStart = tip.clone().addScaledVector(toTip.clone().normalize(),
    -Math.min(BLADE_MM, 0.5 * toTip.length()));
  placeAlong(handle, center, bladeStart);
  placeAlong(blade, bladeStart, tip);
  blade.scale.z = 0.25;  // flat blade
  tipMarker.position.copy(tip);
  scalpel.visible = true;
  state.lastTip = msg.tip.slice();
  state.scalpelPosition = tipMarker.position.toArray();
  table.updateMatrixWorld(true);
  state.scalpelWorld = tipMarker.getWorldPosition(new THREE.Vector3()).toArray();
  addToTrace(msg.tip);
  poseEl.textContent = `frame ${msg.frame}  tip ` +
    msg.tip.map((x) => x.toFixed(1)).join(', ') + ' mm';
}

// ---- the stream ----
const token = new URLSearchParams(window.location.search).get('token');
let retryMs = 500;
let refused = false;

function streamUrl() {
  const url = new URL('ws', window.location.href);
  url.protocol = window.location.protocol === 'https:' ? 'wss:' : 'ws:';
  url.search = token ? '?token=' + encodeURIComponent(token) : '';
  return url.href;
}

function refuse() {
  refused = true;
  setStatus('refused', token
    ? 'Refused by the server: the token in this page\'s address is wrong.'
    : 'Refused by the server: it requires a token. Open this page as ?token=<token>.');
}

function connect() {
  setStatus('connecting', 'connecting to the pose stream');
  const ws = new WebSocket(streamUrl());
  ws.onopen = () => {
    retryMs = 500;
    setStatus('connected', 'connected: waiting for poses');
  };
  ws.onmessage = (event) => {
    let msg;
    try { msg = JSON.parse(event.data); } catch { return; }
    if (msg.type === 'pose') {
      applyPose(msg);
      if (state.status === 'connected') statusEl.textContent = `connected: ${state.poses} poses`;
    } else if (msg.type === 'hello') {
      buildScene(msg.scene);
    } else if (msg.type === 'error') {
      state.error = msg.detail;
      if (msg.error === 'unauthorized') refuse();
    }
  };
  ws.onclose = (event) => {
    if (refused || event.code === 1008) {
      refuse();
      return;
    }
    setStatus('disconnected', `disconnected (code ${event.code}): retrying`);
    setTimeout(connect, retryMs);
    retryMs = Math.min(2 * retryMs, 5000);
  };
}

// ---- AR: three's ARButton (WebXR immersive-ar); the stage goes 0.6 m ahead, 0.3 m down,
// and a select (air tap, screen tap) moves it 0.5 m along the controller's ray ----
document.body.appendChild(ARButton.createButton(renderer, { optionalFeatures: ['local-floor'] }));
renderer.xr.addEventListener('sessionstart', () => {
  state.xr = true;
  scene.background = null;  // see the room
  controls.enabled = false;
  stage.position.set(0, -0.3, -0.6);
});
renderer.xr.addEventListener('sessionend', () => {
  state.xr = false;
  scene.background = background;
  controls.enabled = true;
  stage.position.set(0, 0, 0);
});
const controller = renderer.xr.getController(0);
controller.addEventListener('select', () => {
  stage.position.set(0, 0, -0.5).applyMatrix4(controller.matrixWorld);
});
scene.add(controller);

window.addEventListener('resize', () => {
  camera.aspect = window.innerWidth / window.innerHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(window.innerWidth, window.innerHeight);
});

renderer.setAnimationLoop(() => {
  controls.update();
  renderer.render(scene, camera);
  state.renderedFrames += 1;
});

connect();
