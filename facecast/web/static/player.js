// facecast player page: lists the server's items and device profiles, asks the server what
// its decision chose for the picked pair (GET /items/NAME/decision), then plays the adapted
// item: its glTF with three.js (AnimationMixer), or its animated SVG for SVG terminals.
// Everything comes from this server; nothing is fetched from elsewhere.
//
// window.facecastPlayer (for tests and tools): state, ready() (a promise of the current
// load), pick(item, profile), seek(seconds) (a promise, resolved once that time is drawn),
// pause(), play(); state.time is the time shown in the clip, in seconds. URL parameters
// item=, profile= pick; t=SECONDS pauses at that time.

import * as THREE from 'three';
import { GLTFLoader } from '/player/static/three/loaders/GLTFLoader.js';

const $ = (id) => document.getElementById(id);
const view = $('view');
const params = new URLSearchParams(location.search);

const state = {
  status: 'starting', error: null, item: null, profile: null, decision: null,
  player: null, time: 0, playing: true, clips: 0, meshes: 0, loads: 0,
};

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
  if (mixer && scene) {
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
  current = load($('item').value, $('profile').value);
  return current;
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

async function start() {
  try {
    const [items, profiles] = await Promise.all([getJSON('/items'),
      getJSON('/player/profiles')]);
    fill($('item'), items.filter((i) => !i.error).map((i) => [i.name,
      i.kind === 'didl' ? `${i.name} (Digital Item)` : i.name]), params.get('item'));
    fill($('profile'), profiles.map((p) => [p.name, `${p.name} (${p.player})`]),
      params.get('profile'));
    if (!items.length) {
      state.status = 'error';
      state.error = 'the server has no items';
      setStatus(state.error, true);
      return state;
    }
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
