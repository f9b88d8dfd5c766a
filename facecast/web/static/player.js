// facecast player page: lists the server's items and device profiles, asks the server what
// its decision chose for the picked pair (GET /items/NAME/decision), then plays the adapted
// item: its glTF with three.js (AnimationMixer), or its animated SVG for SVG terminals.
// Everything comes from this server; nothing is fetched from elsewhere.
//
// A live item (listed by GET /items with live: true) plays from the WebSocket
// /player/live/NAME?profile=P: the server decodes each adapted segment and sends per frame
// the node values of the player face's glTF rig (/player/rig: morph weights, rotations,
// translations, scales), or for an SVG profile the triangles to draw; the page shows them at
// the stream's rate, holds the last frame when none comes, and stops at the item's end.
// Picking another profile sends {"context": P}: the server decides again from the next
// segment and the page shows the new decision.
//
// window.facecastPlayer (for tests and tools): state, ready() (a promise of the current
// load), pick(item, profile), seek(seconds) (a promise, resolved once that time is drawn),
// pause(), play(); state.time is the time shown in the clip, in seconds. URL parameters
// item=, profile= pick; t=SECONDS pauses at that time; live=NAME picks a live item. For a
// live item, state.live is its name, state.frame the source frame shown, state.shown how
// many frames were drawn, state.segments how many arrived, state.status 'live' or 'ended'.

import * as THREE from 'three';
import { GLTFLoader } from '/player/static/three/loaders/GLTFLoader.js';

const $ = (id) => document.getElementById(id);
const view = $('view');
const params = new URLSearchParams(location.search);

const state = {
  status: 'starting', error: null, item: null, profile: null, decision: null,
  player: null, time: 0, playing: true, clips: 0, meshes: 0, loads: 0,
  live: null, frame: null, shown: 0, segments: 0, decisions: 0,
};
const liveItems = new Set();
let live = null; // the live item playing: its socket, frames waiting, rig nodes
let rig = null; // the player face's rig (loaded once): its scene and nodes by glTF index

let renderer = null;
let scene = null;
let camera = null;
let mixer = null;
let svg = null;
let clipLength = 0; // seconds of the glTF's longest clip (the actions loop)
let current = Promise.resolve(state);
let token = 0;
let last = performance.now();

function setStatus(text, error = false) {
  const el = $('status');
  el.textContent = text;
  el.className = error ? 'error' : '';
}

async function answer(response, url) {
  if (response.ok) return response;
  let message = `${url}: HTTP ${response.status}`;
  try {
    const body = await response.json();
    if (body && body.error) message = body.error;
  } catch (e) { /* not JSON */ }
  throw new Error(message);
}

async function getJSON(url) {
  return (await answer(await fetch(url), url)).json();
}

function query(profile) {
  return `profile=${encodeURIComponent(profile)}`;
}

function row(table, name, value) {
  const tr = table.insertRow();
  const th = document.createElement('th');
  th.textContent = name;
  tr.appendChild(th);
  tr.insertCell().textContent = value;
}

function showDecision(d) {
  const table = $('chosen');
  table.replaceChildren();
  const chosen = d.decision || {};
  row(table, 'plays as', d.player === 'svg' ? 'animated SVG' : 'glTF (three.js)');
  row(table, 'rendering modes', (d.rendering || []).join(' ') || 'any');
  if (d.display) row(table, 'display', `${d.display[0]} × ${d.display[1]}`);
  if ('mesh_level' in chosen) row(table, 'mesh level', chosen.mesh_level);
  if ('triangles' in chosen) row(table, 'triangles (level)', chosen.triangles);
  for (const [key, value] of Object.entries(chosen)) {
    if (!['mesh_level', 'triangles', 'fps'].includes(key)) row(table, `LoA ${key}`, value);
  }
  if ('fps' in chosen) row(table, 'frame rate', `${chosen.fps} fps`);
  row(table, 'frames', `${d.frames} (${(d.duration || 0).toFixed(2)} s)`);
  row(table, 'stream', `${d.bytes} bytes`);
  row(table, 'face', `${d.face.triangles} triangles (${d.face.source === 'item'
    ? "the item's, at its level" : "the player's"})`);
  row(table, 'server cache', d.cache);
}

function glView(d) {
  if (!renderer) {
    renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    renderer.setPixelRatio(1);
  }
  const c = d.camera;
  renderer.setSize(c.width, c.height);
  view.replaceChildren(renderer.domElement);
  scene = new THREE.Scene();
  const bg = c.background;
  scene.background = new THREE.Color().setRGB(bg[0] / 255, bg[1] / 255, bg[2] / 255,
    THREE.SRGBColorSpace);
  camera = new THREE.PerspectiveCamera(c.fov_y, c.width / c.height, c.near, c.far);
  camera.position.set(...c.eye);
  camera.up.set(...c.up);
  camera.lookAt(...c.target);
  // the software renderer's lights (facecast.player.render3d): ambient 0.30 and a key light
  // of 0.72 toward (-0.35, 0.45, -1) in the camera's (right, up, forward) axes, moving with
  // the camera; three.js's physically based units need them times pi
  scene.add(new THREE.AmbientLight(0xffffff, 0.30 * Math.PI));
  const key = new THREE.DirectionalLight(0xffffff, 0.72 * Math.PI);
  key.position.set(-0.35, 0.45, 1.0); // three's camera looks along its -z
  key.target.position.set(0, 0, 0);
  camera.add(key);
  camera.add(key.target);
  scene.add(camera);
}

async function playGltf(d, url, mine) {
  const response = await answer(await fetch(url), url);
  const data = await response.arrayBuffer();
  const gltf = await new GLTFLoader().parseAsync(data, '');
  if (mine !== token) return;
  let meshes = 0;
  gltf.scene.traverse((node) => {
    if (!node.isMesh) return;
    meshes += 1;
    const m = node.material;
    // glTF's default material (none given) is fully metallic: show it matte instead
    if (m && m.isMeshStandardMaterial && m.metalness === 1 && !m.metalnessMap && !m.name) {
      node.material = m.clone();
      node.material.metalness = 0;
    }
  });
  scene.add(gltf.scene);
  mixer = new THREE.AnimationMixer(gltf.scene);
  for (const clip of gltf.animations) mixer.clipAction(clip).play();
  state.clips = gltf.animations.length;
  clipLength = Math.max(0, ...gltf.animations.map((c) => c.duration));
  state.meshes = meshes;
}

async function playSvg(url, mine) {
  const response = await answer(await fetch(url), url);
  const text = await response.text();
  if (mine !== token) return;
  view.innerHTML = text.slice(text.indexOf('<svg'));
  svg = view.querySelector('svg');
  state.meshes = svg ? svg.querySelectorAll('path').length : 0;
}

function frame() {
  const now = performance.now();
  const dt = (now - last) / 1000;
  last = now;
  if (live) {
    liveTick(dt);
  } else if (mixer && scene) {
    if (state.playing) mixer.update(dt);
    renderer.render(scene, camera);
    state.time = clipLength > 0 ? mixer.time % clipLength : mixer.time;
  } else if (svg) {
    state.time = svg.getCurrentTime();
  }
  requestAnimationFrame(frame);
}

function nextFrame() {
  return new Promise((resolve) => requestAnimationFrame(() => requestAnimationFrame(resolve)));
}

async function load(item, profile) {
  const mine = ++token;
  state.status = 'loading';
  state.error = null;
  state.item = item;
  state.profile = profile;
  mixer = null;
  svg = null;
  if (liveItems.has(item)) return liveLoad(item, profile, mine);
  stopLive();
  setStatus(`adapting ${item} for ${profile}…`);
  try {
    const base = `/items/${encodeURIComponent(item)}`;
    const d = await getJSON(`${base}/decision?${query(profile)}`);
    if (mine !== token) return state;
    state.decision = d;
    state.player = d.player;
    showDecision(d);
    if (d.player === 'svg') {
      view.replaceChildren();
      await playSvg(`${base}/svg?${query(profile)}`, mine);
    } else {
      glView(d);
      await playGltf(d, `${base}/gltf?${query(profile)}`, mine);
    }
    if (mine !== token) return state;
    if (!state.playing) pause();
    state.loads += 1;
    state.status = 'playing';
    setStatus(`${item} for ${profile}: ${d.frames} frames at ${d.fps} fps`);
    await nextFrame();
  } catch (err) {
    if (mine !== token) return state;
    state.status = 'error';
    state.error = String(err.message || err);
    setStatus(state.error, true);
  }
  return state;
}

function pick(item, profile) {
  if (item !== undefined) $('item').value = item;
  if (profile !== undefined) $('profile').value = profile;
  const name = $('item').value;
  if (live && live.item === name && live.open) {
    current = liveContext($('profile').value);
  } else {
    current = load(name, $('profile').value);
  }
  return current;
}

// ------------------------------------------------------------------------------ live items
function stopLive() {
  if (!live) return;
  live.open = false;
  live.ws.close();
  live = null;
}

function liveDecision(m) {
  const table = $('chosen');
  table.replaceChildren();
  const chosen = m.decision || {};
  row(table, 'live item', `${state.live} (from segment ${m.from_segment})`);
  row(table, 'plays as', m.player === 'svg' ? 'SVG, frame by frame' : 'glTF rig (three.js)');
  for (const [key, value] of Object.entries(chosen)) {
    if (key !== 'fps') row(table, key in { mesh_level: 1, triangles: 1 } ? key : `LoA ${key}`,
      value);
  }
  if ('fps' in chosen) row(table, 'frame rate', `${chosen.fps} fps`);
  if (live && live.face) row(table, 'face', `${live.face.triangles} triangles (the player's)`);
}

async function loadRig(url) {
  if (rig) return rig;
  const response = await answer(await fetch(url), url);
  const gltf = await new GLTFLoader().parseAsync(await response.arrayBuffer(), '');
  const nodes = new Map();
  let meshes = 0;
  gltf.scene.traverse((node) => {
    const found = gltf.parser.associations.get(node);
    if (found && found.nodes !== undefined) nodes.set(found.nodes, node);
    if (node.isMesh) meshes += 1;
  });
  rig = { scene: gltf.scene, nodes, meshes };
  return rig;
}

function svgView(camera) {
  const ns = 'http://www.w3.org/2000/svg';
  const root = document.createElementNS(ns, 'svg');
  root.setAttribute('width', camera.width);
  root.setAttribute('height', camera.height);
  root.setAttribute('viewBox', `0 0 ${camera.width} ${camera.height}`);
  const bg = document.createElementNS(ns, 'rect');
  bg.setAttribute('width', camera.width);
  bg.setAttribute('height', camera.height);
  bg.setAttribute('fill', `rgb(${camera.background.join(',')})`);
  root.appendChild(bg);
  const group = document.createElementNS(ns, 'g');
  group.setAttribute('stroke-width', '0.5');
  group.setAttribute('stroke-linejoin', 'round');
  root.appendChild(group);
  view.replaceChildren(root);
  return { ns, group, paths: [] };
}

async function liveHello(m) {
  live.kind = m.player;
  live.channels = m.channels;
  live.width = m.width;
  live.face = m.face;
  live.last = null;
  live.queue = [];
  state.player = m.player;
  state.profile = m.profile;
  if (m.player === 'svg') {
    scene = null;
    live.svg = svgView(m.camera);
  } else {
    live.svg = null;
    glView(m);
    const r = await loadRig(m.rig);
    scene.add(r.scene);
    state.meshes = r.meshes;
  }
  state.status = 'live';
  setStatus(`${state.live} for ${m.profile}: live`);
}

function liveSegment(head, data) {
  state.segments += 1;
  live.fps = head.fps;
  if (live.kind === 'svg') {
    let at = 0;
    head.triangles.forEach((n, k) => {
      live.queue.push({ index: head.first_frame + k, svg: new DataView(data, at, n * 28), n });
      at += n * 28;
    });
  } else {
    const values = new Float32Array(data);
    const w = head.width;
    for (let k = 0; k < head.frames; k += 1) {
      live.queue.push({ index: head.first_frame + k, values: values.subarray(k * w, k * w + w) });
    }
  }
}

function drawRig(values) {
  let at = 0;
  for (const c of live.channels) {
    const node = rig.nodes.get(c.node);
    if (node) {
      if (c.path === 'weights') {
        const w = node.morphTargetInfluences;
        for (let i = 0; i < c.size; i += 1) w[i] = values[at + i];
      } else if (c.path === 'rotation') {
        node.quaternion.set(values[at], values[at + 1], values[at + 2], values[at + 3]);
      } else if (c.path === 'translation') {
        node.position.set(values[at], values[at + 1], values[at + 2]);
      } else if (c.path === 'scale') {
        node.scale.set(values[at], values[at + 1], values[at + 2]);
      }
    }
    at += c.size;
  }
}

function drawSvg(f) {
  const { ns, group, paths } = live.svg;
  const d = f.svg;
  for (let i = 0; i < f.n; i += 1) {
    let p = paths[i];
    if (!p) {
      p = document.createElementNS(ns, 'path');
      group.appendChild(p);
      paths.push(p);
    }
    const o = i * 28;
    const xy = [];
    for (let j = 0; j < 6; j += 1) xy.push(d.getFloat32(o + 4 * j, true).toFixed(1));
    p.setAttribute('d', `M${xy[0]} ${xy[1]}L${xy[2]} ${xy[3]}L${xy[4]} ${xy[5]}Z`);
    const colour = `rgb(${d.getUint8(o + 24)},${d.getUint8(o + 25)},${d.getUint8(o + 26)})`;
    p.setAttribute('fill', colour);
    p.setAttribute('stroke', colour);
    p.removeAttribute('display');
  }
  for (let i = f.n; i < paths.length; i += 1) paths[i].setAttribute('display', 'none');
}

function liveTick(dt) {
  // the stream's rate; a backlog over two seconds is dropped to its newest second
  if (state.playing) live.clock += dt * (live.fps || 25);
  const most = 2 * (live.fps || 25);
  if (live.queue.length > most) live.queue.splice(0, live.queue.length - most / 2);
  let next = null;
  while (live.clock >= 1 && live.queue.length) {
    next = live.queue.shift();
    live.clock -= 1;
  }
  if (!live.queue.length) live.clock = Math.min(live.clock, 1);
  if (next) {
    if (live.kind === 'svg') drawSvg(next); else drawRig(next.values);
    live.last = next;
    state.frame = next.index;
    state.shown += 1;
    state.time = next.index / (live.fps || 25);
  }
  if (live.kind !== 'svg' && scene && rig) renderer.render(scene, camera);
}

function liveMessage(ev, resolve) {
  if (!live || ev.target !== live.ws) return Promise.resolve();
  if (typeof ev.data !== 'string') {
    const head = live.head;
    live.head = null;
    if (head && live.kind) liveSegment(head, ev.data);
    return Promise.resolve();
  }
  const m = JSON.parse(ev.data);
  if (m.type === 'player') return liveHello(m).then(() => resolve(state));
  if (m.type === 'decision') {
    state.decision = m;
    state.decisions += 1;
    liveDecision(m);
  } else if (m.type === 'segment') {
    live.head = m;
  } else if (m.type === 'end') {
    state.status = 'ended';
    setStatus(`${state.live}: the live item ended`);
    resolve(state);
  } else if (m.type === 'error') {
    state.status = 'error';
    state.error = m.error;
    setStatus(m.error, true);
    resolve(state);
  }
  return Promise.resolve();
}

function liveLoad(item, profile, mine) {
  stopLive();
  state.live = item;
  state.frame = null;
  state.shown = 0;
  state.segments = 0;
  state.decisions = 0;
  setStatus(`joining the live item ${item} for ${profile}…`);
  const scheme = location.protocol === 'https:' ? 'wss' : 'ws';
  const ws = new WebSocket(`${scheme}://${location.host}/player/live/`
    + `${encodeURIComponent(item)}?${query(profile)}`);
  ws.binaryType = 'arraybuffer';
  live = { item, ws, open: true, queue: [], clock: 0, chain: Promise.resolve(), head: null };
  const mine_live = live;
  return new Promise((resolve) => {
    ws.onmessage = (ev) => {
      mine_live.chain = mine_live.chain.then(() => liveMessage(ev, resolve)).catch((err) => {
        state.status = 'error';
        state.error = String(err.message || err);
        setStatus(state.error, true);
        resolve(state);
      });
    };
    ws.onclose = () => {
      mine_live.chain = mine_live.chain.then(() => {
        mine_live.open = false;
        if (live === mine_live && state.status === 'live') {
          state.status = 'ended';
          setStatus(`${item}: the connection closed`);
        }
        resolve(state);
      });
    };
    ws.onerror = () => {
      if (mine !== token) return;
      state.status = 'error';
      state.error = `cannot join the live item ${item}`;
      setStatus(state.error, true);
      resolve(state);
    };
  });
}

function liveContext(profile) {
  const before = state.decisions;
  live.ws.send(JSON.stringify({ context: profile }));
  state.profile = profile;
  setStatus(`${state.live}: asking for ${profile}…`);
  return new Promise((resolve) => {
    const wait = () => {
      if (state.decisions > before || !live || !live.open) resolve(state);
      else setTimeout(wait, 20);
    };
    wait();
  });
}

function pause() {
  state.playing = false;
  if (svg) svg.pauseAnimations();
  $('toggle').textContent = 'Play';
}

function play() {
  state.playing = true;
  if (svg) svg.unpauseAnimations();
  last = performance.now();
  $('toggle').textContent = 'Pause';
}

async function seek(seconds) {
  if (mixer) mixer.setTime(seconds);
  if (svg) svg.setCurrentTime(seconds);
  await nextFrame();
  return state.time;
}

function fill(select, names, wanted) {
  select.replaceChildren();
  for (const [value, label] of names) {
    const option = document.createElement('option');
    option.value = value;
    option.textContent = label;
    select.appendChild(option);
  }
  if (wanted && names.some(([v]) => v === wanted)) select.value = wanted;
}

async function refreshLive() {
  // live items come and go: add the new ones to the list (the one playing stays)
  try {
    const items = await getJSON('/items');
    for (const i of items) {
      if (!i.live || liveItems.has(i.name)) continue;
      liveItems.add(i.name);
      const option = document.createElement('option');
      option.value = i.name;
      option.textContent = `${i.name} (live)`;
      $('item').appendChild(option);
    }
  } catch (e) { /* the next refresh may do */ }
}

async function start() {
  try {
    const [items, profiles] = await Promise.all([getJSON('/items'),
      getJSON('/player/profiles')]);
    const wanted = params.get('live');
    if (wanted && !items.some((i) => i.name === wanted)) items.push({ name: wanted, live: true });
    for (const i of items) if (i.live) liveItems.add(i.name);
    fill($('item'), items.filter((i) => !i.error).map((i) => [i.name,
      i.live ? `${i.name} (live)` : i.kind === 'didl' ? `${i.name} (Digital Item)` : i.name]),
    wanted || params.get('item'));
    fill($('profile'), profiles.map((p) => [p.name, `${p.name} (${p.player})`]),
      params.get('profile'));
    if (!items.length) {
      state.status = 'error';
      state.error = 'the server has no items';
      setStatus(state.error, true);
      return state;
    }
    setInterval(refreshLive, 5000);
    $('item').addEventListener('change', () => pick());
    $('profile').addEventListener('change', () => pick());
    $('toggle').addEventListener('click', () => (state.playing ? pause() : play()));
    const t = params.get('t');
    if (t !== null) pause();
    await pick();
    if (t !== null) await seek(Number(t));
  } catch (err) {
    state.status = 'error';
    state.error = String(err.message || err);
    setStatus(state.error, true);
  }
  return state;
}

window.facecastPlayer = { state, ready: () => current, pick, seek, pause, play };
current = start();
requestAnimationFrame(frame);
