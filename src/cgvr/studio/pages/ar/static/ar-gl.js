// WebGL2 drawing of the virtual object over the live video, with the camera the server tracked:
// projection from the intrinsics K (OpenCV pinhole: x right, y down, z forward), model-view from
// the plane's pose (rvec, tvec). Page-local because the shared viewer (kit/gl) orbits its own
// camera and has no setter for a calibrated camera matrix.

const VS = `#version 300 es
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 normal;
layout(location = 2) in vec3 color;
uniform mat4 modelView;
uniform mat4 projection;
out vec3 vColor;
out vec3 vNormal;
out vec3 vPos;
void main() {
  vec4 p = modelView * vec4(position, 1.0);
  vPos = p.xyz;
  vNormal = mat3(modelView) * normal;
  vColor = color;
  gl_Position = projection * p;
}`;

const FS = `#version 300 es
precision highp float;
in vec3 vColor;
in vec3 vNormal;
in vec3 vPos;
uniform float lit;
out vec4 outColor;
void main() {
  // head light: the light sits at the camera (as the CPU renderer of the video output)
  float lambert = abs(dot(normalize(vNormal), normalize(-vPos)));
  float k = mix(1.0, 0.35 + 0.65 * lambert, lit);
  outColor = vec4(vColor * k, 1.0);
}`;

/** Rotation matrix (row-major 3×3) of a Rodrigues vector. */
export function rodrigues(r) {
  const th = Math.hypot(r[0], r[1], r[2]);
  if (th < 1e-12) return [1, 0, 0, 0, 1, 0, 0, 0, 1];
  const [x, y, z] = r.map((v) => v / th);
  const c = Math.cos(th), s = Math.sin(th), C = 1 - c;
  return [c + x * x * C, x * y * C - z * s, x * z * C + y * s,
    y * x * C + z * s, c + y * y * C, y * z * C - x * s,
    z * x * C - y * s, z * y * C + x * s, c + z * z * C];
}

/** Column-major GL projection of the pinhole camera K for a width × height image. */
export function projectionFromK(K, width, height, near = 0.01, far = 100) {
  const fx = K[0][0], fy = K[1][1], cx = K[0][2], cy = K[1][2];
  const m = new Float32Array(16);
  // x_clip = (2fx/W) X + (2cx/W − 1) Z ;  y_clip = −(2fy/H) Y + (1 − 2cy/H) Z ;  w = Z
  m[0] = (2 * fx) / width;
  m[8] = (2 * cx) / width - 1;
  m[5] = (-2 * fy) / height;
  m[9] = 1 - (2 * cy) / height;
  m[10] = (far + near) / (far - near);
  m[14] = (-2 * far * near) / (far - near);
  m[11] = 1;
  return m;
}

/** Column-major model-view of the pose (plane → camera: x_cam = R X + t). */
export function modelViewFromPose(rvec, tvec) {
  const R = rodrigues(rvec);
  return new Float32Array([
    R[0], R[3], R[6], 0,
    R[1], R[4], R[7], 0,
    R[2], R[5], R[8], 0,
    tvec[0], tvec[1], tvec[2], 1,
  ]);
}

/** The cube of the video renderer (cgvr.ar.render.cube): side `size`, standing on the plane. */
function cubeMesh(size) {
  const s = size / 2;
  const faces = [
    [[0, 0, 1], [0.95, 0.75, 0.2]], [[0, 0, -1], [0.4, 0.4, 0.4]],
    [[1, 0, 0], [0.85, 0.25, 0.25]], [[-1, 0, 0], [0.25, 0.6, 0.9]],
    [[0, 1, 0], [0.3, 0.8, 0.35]], [[0, -1, 0], [0.75, 0.4, 0.85]],
  ];
  const data = [];
  for (const [n, c] of faces) {
    // two axes spanning the face
    const a = n[0] === 0 ? [n[1], n[2], n[0]] : [0, 1, 0];
    const b = [n[1] * a[2] - n[2] * a[1], n[2] * a[0] - n[0] * a[2], n[0] * a[1] - n[1] * a[0]];
    const a2 = [b[1] * n[2] - b[2] * n[1], b[2] * n[0] - b[0] * n[2], b[0] * n[1] - b[1] * n[0]];
    const corner = (u, v) => [0, 1, 2].map((k) => n[k] * s + a2[k] * s * u + b[k] * s * v + (k === 2 ? s : 0));
    const q = [corner(-1, -1), corner(1, -1), corner(1, 1), corner(-1, 1)];
    for (const i of [0, 1, 2, 0, 2, 3]) data.push(...q[i], ...n, ...c);
  }
  return { data: new Float32Array(data), mode: "triangles", lit: 1 };
}

/** Three axes X (red), Y (green), Z (blue, out of the plane) of length `size`. */
function axesMesh(size) {
  const data = [];
  for (const [end, col] of [[[size, 0, 0], [1, 0.2, 0.2]], [[0, size, 0], [0.2, 0.8, 0.2]],
    [[0, 0, size], [0.2, 0.6, 1]]]) {
    data.push(0, 0, 0, 0, 0, 1, ...col, ...end, 0, 0, 1, ...col);
  }
  return { data: new Float32Array(data), mode: "lines", lit: 0 };
}

/** An uploaded mesh as the server fitted it (GET /api/ar/object/{id}/mesh): flat-shaded
 * triangles, each with its face normal, as the CPU renderer of the video output draws it. */
export function meshFromObject(obj) {
  const P = obj.positions, T = obj.triangles, C = obj.colors;
  const data = new Float32Array((T.length / 3) * 27);
  let o = 0;
  for (let t = 0; t < T.length; t += 3) {
    const a = T[t] * 3, b = T[t + 1] * 3, c = T[t + 2] * 3;
    const e1 = [P[b] - P[a], P[b + 1] - P[a + 1], P[b + 2] - P[a + 2]];
    const e2 = [P[c] - P[a], P[c + 1] - P[a + 1], P[c + 2] - P[a + 2]];
    const n = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
    const len = Math.hypot(n[0], n[1], n[2]) || 1;
    for (const v of [a, b, c]) {
      data.set([P[v], P[v + 1], P[v + 2], n[0] / len, n[1] / len, n[2] / len, C[v], C[v + 1], C[v + 2]], o);
      o += 9;
    }
  }
  return { data, mode: "triangles", lit: 1 };
}

function compile(gl, type, source) {
  const sh = gl.createShader(type);
  gl.shaderSource(sh, source);
  gl.compileShader(sh);
  if (!gl.getShaderParameter(sh, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(sh));
  return sh;
}

/** A WebGL2 overlay on `canvas`; null when the browser has no WebGL2 (the caller falls back). */
export function createOverlay(canvas) {
  const gl = canvas.getContext("webgl2", { alpha: true, premultipliedAlpha: true, antialias: true,
    preserveDrawingBuffer: true });
  if (!gl) return null;
  const prog = gl.createProgram();
  gl.attachShader(prog, compile(gl, gl.VERTEX_SHADER, VS));
  gl.attachShader(prog, compile(gl, gl.FRAGMENT_SHADER, FS));
  gl.linkProgram(prog);
  if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(prog));
  const loc = { mv: gl.getUniformLocation(prog, "modelView"),
    proj: gl.getUniformLocation(prog, "projection"), lit: gl.getUniformLocation(prog, "lit") };
  const vao = gl.createVertexArray();
  const vbo = gl.createBuffer();
  gl.bindVertexArray(vao);
  gl.bindBuffer(gl.ARRAY_BUFFER, vbo);
  for (let i = 0; i < 3; i++) {
    gl.enableVertexAttribArray(i);
    gl.vertexAttribPointer(i, 3, gl.FLOAT, false, 36, i * 12);
  }
  let meshKey = null, mesh = null;

  function clear() {
    gl.viewport(0, 0, canvas.width, canvas.height);
    gl.clearColor(0, 0, 0, 0);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
  }

  /** Draw `kind` ("cube" | "axes" | "mesh") of `size` plane widths with the server's answer;
   * for "mesh", `object` is the fitted mesh the server sent (see meshFromObject). */
  function draw(kind, size, answer, width, height, object = null) {
    if (canvas.width !== width || canvas.height !== height) {
      canvas.width = width;
      canvas.height = height;
    }
    clear();
    if (!answer.tracked || !answer.rvec || !answer.K || kind === "none") {
      delete canvas.dataset.pose;
      return;
    }
    if (kind === "mesh" && !object) kind = "cube";
    const key = kind === "mesh" ? `mesh:${object.id}:${object.size}` : `${kind}:${size}`;
    if (key !== meshKey) {
      if (kind === "mesh") mesh = meshFromObject(object);
      else mesh = kind === "axes" ? axesMesh(size) : cubeMesh(size);
      meshKey = key;
      gl.bindBuffer(gl.ARRAY_BUFFER, vbo);
      gl.bufferData(gl.ARRAY_BUFFER, mesh.data, gl.STATIC_DRAW);
    }
    gl.useProgram(prog);
    gl.enable(gl.DEPTH_TEST); // hidden surfaces removed by the z-buffer
    gl.uniformMatrix4fv(loc.proj, false, projectionFromK(answer.K, width, height));
    gl.uniformMatrix4fv(loc.mv, false, modelViewFromPose(answer.rvec, answer.tvec));
    gl.uniform1f(loc.lit, mesh.lit);
    gl.bindVertexArray(vao);
    gl.drawArrays(mesh.mode === "lines" ? gl.LINES : gl.TRIANGLES, 0, mesh.data.length / 9);
    // what was drawn, for a test to project itself and compare with the pixels
    canvas.dataset.pose = JSON.stringify({ kind, size, rvec: answer.rvec, tvec: answer.tvec,
      K: answer.K, width, height, frame: answer.frame,
      triangles: mesh.mode === "triangles" ? mesh.data.length / 27 : 0 });
  }

  return { draw, clear, gl };
}
