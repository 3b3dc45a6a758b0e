"use strict";
// The cell in 3D (three.js r111, Debian's libjs-three, served by c3-teleop as three.min.js).
// Every shape comes from the controller: the model (bases, capsule radii, safe boxes, the
// cell box) once per connection, the key points of each arm's capsules (commanded and
// measured), the hand targets and the closest inter-arm pair in every frame. The page draws
// what the supervisor checks; it computes no kinematics of its own.
(function () {
  const view = { ready: false, error: null, arms: {}, renders: 0, points: {}, closest: null };
  view.drawn = (arm, which) => (view.points[arm] || {})[which] || null;
  window.c3ui.view = view;
  const host = document.getElementById("scene");
  const note = document.getElementById("scene-note");
  const ARM_COLOUR = { left: 0x42a5f5, right: 0xffa726 };

  if (typeof THREE === "undefined") {
    view.error = "three.js did not load (ui.three_js_file: apt-get install libjs-three)";
    note.textContent = "no 3D view: " + view.error;
    return;
  }
  let renderer;
  try {
    renderer = new THREE.WebGLRenderer({ antialias: true });
  } catch (e) {
    view.error = "no WebGL in this browser: " + e.message;
    note.textContent = "no 3D view: " + view.error;
    return;
  }
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  host.appendChild(renderer.domElement);
  const label = document.createElement("div");  // the closest distance, beside its line
  label.className = "scene-label";
  host.appendChild(label);

  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0x20262e);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x404050, 0.9));
  const sun = new THREE.DirectionalLight(0xffffff, 0.6);
  sun.position.set(2, -1, 3);
  scene.add(sun);
  const camera = new THREE.PerspectiveCamera(40, 1, 0.01, 50);
  camera.up.set(0, 0, 1);  // world z is up: the arms hang from the ceiling (z = 0)

  // The camera orbits a point: drag to turn, wheel to zoom (no OrbitControls in r111's
  // UMD build, and this is all the page needs).
  const orbit = { target: new THREE.Vector3(), azimuth: 0.5, elevation: 0.25, distance: 3 };
  function placeCamera() {
    const c = Math.cos(orbit.elevation);
    camera.position.set(orbit.target.x + orbit.distance * c * Math.cos(orbit.azimuth),
                        orbit.target.y + orbit.distance * c * Math.sin(orbit.azimuth),
                        orbit.target.z + orbit.distance * Math.sin(orbit.elevation));
    camera.lookAt(orbit.target);
    dirty = true;
  }
  let drag = null, dirty = true;
  renderer.domElement.addEventListener("pointerdown", (e) => { drag = { x: e.clientX, y: e.clientY }; });
  window.addEventListener("pointerup", () => { drag = null; });
  window.addEventListener("pointermove", (e) => {
    if (!drag) return;
    orbit.azimuth -= (e.clientX - drag.x) * 0.01;
    orbit.elevation = Math.max(-1.5, Math.min(1.5, orbit.elevation + (e.clientY - drag.y) * 0.01));
    drag = { x: e.clientX, y: e.clientY };
    placeCamera();
  });
  renderer.domElement.addEventListener("wheel", (e) => {
    e.preventDefault();
    orbit.distance = Math.max(0.5, Math.min(10, orbit.distance * Math.exp(e.deltaY * 0.001)));
    placeCamera();
  }, { passive: false });

  const v3 = (a) => new THREE.Vector3(a[0], a[1], a[2]);
  function boxLines(box, colour, opacity) {
    const lo = v3(box.lo), hi = v3(box.hi);
    const g = new THREE.BoxGeometry(hi.x - lo.x, hi.y - lo.y, hi.z - lo.z);
    const lines = new THREE.LineSegments(new THREE.EdgesGeometry(g),
      new THREE.LineBasicMaterial({ color: colour, transparent: opacity < 1, opacity: opacity }));
    lines.position.copy(lo.clone().add(hi).multiplyScalar(0.5));
    return lines;
  }
  function boxSolid(box, colour, opacity) {
    const lo = v3(box.lo), hi = v3(box.hi);
    const m = new THREE.Mesh(new THREE.BoxGeometry(hi.x - lo.x, hi.y - lo.y, hi.z - lo.z),
      new THREE.MeshBasicMaterial({ color: colour, transparent: true, opacity: opacity, depthWrite: false }));
    m.position.copy(lo.clone().add(hi).multiplyScalar(0.5));
    return m;
  }

  // One arm's body: a capsule per segment (a cylinder between two key points, a sphere at
  // each point), radii from the supervisor's model.
  const unitCylinder = new THREE.CylinderGeometry(1, 1, 1, 20, 1, true);
  const unitSphere = new THREE.SphereGeometry(1, 16, 12);
  function armBody(radii, material, grow) {
    const group = new THREE.Group();
    group.userData.segments = radii.map((radius) => {
      const r = radius * grow;  // the ghost wraps the solid: seen where they part
      const cyl = new THREE.Mesh(unitCylinder, material);
      const ball = new THREE.Mesh(unitSphere, material);
      group.add(cyl, ball);
      return { r: r, cyl: cyl, ball: ball };
    });
    group.userData.tip = new THREE.Mesh(unitSphere, material);
    group.add(group.userData.tip);
    return group;
  }
  const yAxis = new THREE.Vector3(0, 1, 0);
  function poseBody(group, pts) {
    const segs = group.userData.segments;
    for (let k = 0; k < segs.length; ++k) {
      const a = v3(pts[k]), b = v3(pts[k + 1]), s = segs[k];
      const d = b.clone().sub(a), len = d.length();
      s.cyl.visible = len > 1e-6;
      if (s.cyl.visible) {
        s.cyl.position.copy(a).add(b).multiplyScalar(0.5);
        s.cyl.scale.set(s.r, len, s.r);
        s.cyl.quaternion.setFromUnitVectors(yAxis, d.divideScalar(len));
      }
      s.ball.position.copy(a);
      s.ball.scale.setScalar(s.r);
    }
    const last = segs[segs.length - 1];
    group.userData.tip.position.copy(v3(pts[pts.length - 1]));
    group.userData.tip.scale.setScalar(last.r);
  }

  let world = null;  // everything drawn from the model: rebuilt when a new model comes
  function build(model) {
    if (world) scene.remove(world);
    world = new THREE.Group();
    scene.add(world);
    const cell = model.cell_box_world;
    world.add(boxLines(cell, 0xb0bec5, 0.8));
    const ceiling = new THREE.GridHelper(2.5, 25, 0x607080, 0x3a4450);
    ceiling.rotation.x = Math.PI / 2;  // GridHelper lies in xz; the ceiling is the plane z = 0
    world.add(ceiling);
    for (const arm of ["left", "right"]) {
      const m = model.arms[arm];
      const colour = ARM_COLOUR[arm];
      world.add(boxSolid(m.safe_box_world, colour, 0.08), boxLines(m.safe_box_world, colour, 0.6));
      const commanded = armBody(m.capsule_radius_m, new THREE.MeshLambertMaterial({ color: colour }), 1.0);
      const measured = armBody(m.capsule_radius_m, new THREE.MeshBasicMaterial(
        { color: 0xffffff, transparent: true, opacity: 0.22, depthWrite: false }), 1.12);
      const target = new THREE.AxesHelper(0.1);
      target.matrixAutoUpdate = false;
      target.visible = false;
      commanded.visible = measured.visible = false;  // until the first scene
      world.add(commanded, measured, target);
      view.arms[arm] = { commanded: commanded, measured: measured, target: target };
    }
    const ends = new THREE.BufferGeometry();
    ends.setAttribute("position", new THREE.Float32BufferAttribute(new Float32Array(6), 3));
    const line = new THREE.Line(ends, new THREE.LineBasicMaterial({ color: 0xff5252 }));
    line.frustumCulled = false;  // its ends move every frame: no stale bounding sphere
    line.visible = false;
    world.add(line);
    view.closestLine = line;
    const lo = v3(cell.lo), hi = v3(cell.hi);
    orbit.target.copy(lo.clone().add(hi).multiplyScalar(0.5));
    orbit.distance = 1.25 * lo.distanceTo(hi);
    placeCamera();
    note.textContent = "blue: left arm, orange: right arm (the supervisor's capsules, commanded); " +
      "white ghost: measured; axes: each hand's target frame; boxes: safe boxes and the cell box; " +
      "red: the closest points of the two arms, with the distance between their surfaces. " +
      "Drag to turn, wheel to zoom.";
    view.ready = true;
  }

  const targetMatrix = new THREE.Matrix4();
  function update(s) {
    if (!world || !s) return;
    for (const arm of ["left", "right"]) {
      const a = s.arms[arm], v = view.arms[arm];
      poseBody(v.commanded, a.cmd_points);
      poseBody(v.measured, a.act_points);
      v.commanded.visible = v.measured.visible = true;
      view.points[arm] = { cmd: a.cmd_points, act: a.act_points };
      v.target.visible = !!a.target;
      if (a.target) {
        const R = a.target.R, p = a.target.p;
        targetMatrix.set(R[0], R[1], R[2], p[0], R[3], R[4], R[5], p[1], R[6], R[7], R[8], p[2], 0, 0, 0, 1);
        v.target.matrix.copy(targetMatrix);
      }
    }
    const c = s.closest;
    view.closest = c;
    view.closestLine.visible = !!c;
    if (c) {
      const pos = view.closestLine.geometry.attributes.position;  // updated in place
      pos.array.set([c.a[0], c.a[1], c.a[2], c.b[0], c.b[1], c.b[2]]);
      pos.needsUpdate = true;
      label.dataset.mid = JSON.stringify([(c.a[0] + c.b[0]) / 2, (c.a[1] + c.b[1]) / 2, (c.a[2] + c.b[2]) / 2]);
      label.textContent = (c.distance_m * 1000).toFixed(0) + " mm";
    }
    dirty = true;
  }

  function placeLabel() {
    if (!view.closest) { label.style.display = "none"; return; }
    const p = v3(JSON.parse(label.dataset.mid)).project(camera);
    label.style.display = p.z < 1 ? "block" : "none";
    label.style.left = ((p.x + 1) / 2 * host.clientWidth + 6) + "px";
    label.style.top = ((1 - p.y) / 2 * host.clientHeight - 8) + "px";
  }

  let size = [0, 0];
  function frame() {
    requestAnimationFrame(frame);
    const w = host.clientWidth, h = host.clientHeight;
    if (w !== size[0] || h !== size[1]) {
      size = [w, h];
      renderer.setSize(w, h);
      camera.aspect = w / Math.max(1, h);
      camera.updateProjectionMatrix();
      dirty = true;
    }
    if (!dirty) return;  // nothing new: no GPU work (the page may run for hours)
    dirty = false;
    renderer.render(scene, camera);
    placeLabel();
    view.renders++;
  }
  window.c3ui.onModel(build);
  window.c3ui.onScene(update);
  requestAnimationFrame(frame);
})();
