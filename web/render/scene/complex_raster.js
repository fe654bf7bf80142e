// @ts-check
/**
 * Rasterising a 2-complex into a layer's shape and depth (DESIGN.md §7, docs/complex.md): a
 * port of server/scene/complex_raster.py (with complex.py's face_corners) so that the editor
 * can re-rasterise a complex layer while a point is dragged; the patch maths is in
 * complex_patch.js (re-exported here, as Python has it in one module). The Python module is the
 * reference, and web/tests/scene/complex_raster.test.js holds the two together; names and
 * order follow it. Patch layout as there: corner k at (0, 0), (1, 0), (1, 1), (0, 1); edge 0
 * is v = 0, edge 1 u = 1, edge 2 v = 1 (run toward u = 0), edge 3 u = 0 (toward v = 0).
 *
 * Only the search for a sample's (u, v) differs (JS has no KD-tree). Python starts Newton at
 * the nearest point of a (u, v) sampling; here a (u, v) grid is forward-rasterised instead:
 * each cell's two triangles give the samples in them, or within a bound of how far the patch
 * strays from the triangle, their barycentric (u, v) as the start. Every point of the patch
 * is that close to a triangle, so wherever the patch is one sheet Newton reaches the same
 * (u, v) from either start; the iteration and the on-patch test (residual under 1e-5 px,
 * (u, v) kept in the square) are Python's, step for step. Two shortcuts change no result:
 * a sample deep enough inside a triangle is on the patch without Newton (a degree argument,
 * see triangle), and only the samples whose values are used (a pixel's centre, or a fringe
 * pixel's covered ones) are solved to convergence; the others stop once on the patch.
 */


import { clip, repr, roundHalfEven } from './numeric.js';
import {
  FOR_COVERAGE, FOR_VALUES, ON_PATCH_PX, UV, VALUES, defaultCorners, facePatch, netAt, newton,
  valuesAt,
} from './complex_patch.js';

export {
  coons, defaultCorners, edgeField, faceCorners, facePatch, invert, patchField, patchPosition,
  patchThickness,
} from './complex_patch.js';

/** @typedef {import('./complex_patch.js').Complex} Complex */
/** @typedef {import('./complex_patch.js').FacePatch} FacePatch */

/** Samples rasterised together (bounds the memory of a band of sample rows). */
const BAND_SAMPLES = 1 << 19;
/** Slack of the point-in-triangle test, so that no sample falls between two triangles. */
const INSIDE_EPS = 1e-9;

/**
 * @typedef {object} Raster
 * @property {Float32Array} shape height·width·4, row 0 = top: RGBA, ``normal_gl``
 * @property {Float32Array} depth height·width: z in pixels where alpha > 0, else 0
 * @property {number} width
 * @property {number} height
 */

/**
 * A face ready to rasterise (``_prepare``): the patch's (x, y) on a (u, v) grid of cells
 * about 3 px across (4 to 160 a side: Python's 1.5 px suit a nearest-sample search, and
 * here fewer, larger triangles are faster while starts stay good), how far the patch
 * strays from its cells' triangles, and the net's bounding box (which holds the patch).
 *
 * @typedef {object} Prepared
 * @property {FacePatch} patch
 * @property {number} n samples a side: ``grid[2(i·n + j)]`` is (x, y) at ``(i, j)/(n − 1)``
 * @property {Float64Array} grid
 * @property {number[]} box x0, y0, x1, y1
 * @property {number} stray see {@link stray}
 */

/** @param {FacePatch} patch @returns {Prepared} */
function prepare(patch) {
  const [xs, ys] = [patch.xy.subarray(0, 16), patch.xy.subarray(16)];
  const box = [Math.min(...xs), Math.min(...ys), Math.max(...xs), Math.max(...ys)];
  const n = Math.min(161, Math.max(5, Math.ceil(Math.max(box[2] - box[0], box[3] - box[1]) / 3) + 1));
  const grid = new Float64Array(2 * n * n);
  for (let i = 0; i < n; i++) {
    for (let j = 0; j < n; j++) {
      grid[2 * (i * n + j)] = netAt(patch.net, 0, i / (n - 1), j / (n - 1));
      grid[2 * (i * n + j) + 1] = netAt(patch.net, 1, i / (n - 1), j / (n - 1));
    }
  }
  return { patch, n, grid, box, stray: stray(patch.xy, 1.0 / (n - 1)) };
}

/**
 * How far the patch can stray from the affine map through its values at a cell triangle's
 * corners (legs h): ``M·R²/2`` with ``R² = h²/2`` the circumradius², M a bound on the second
 * derivative along any direction from the net's second differences (``|P_uu| ≤ 6·max|Δ²_u|``,
 * ``|P_uv| ≤ 9·max|Δ_uΔ_v|``), with slack for rounding.
 *
 * @param {Float64Array} xy @param {number} h
 */
function stray(xy, h) {
  let [uu, vv, uv] = [0.0, 0.0, 0.0];
  /** @param {(c: number) => number} f */
  const norm = (f) => Math.hypot(f(0), f(16));
  for (let i = 0; i < 4; i++) {
    for (let j = 0, k = 4 * i; j < 4; j++, k++) {
      if (i < 2) uu = Math.max(uu, norm((c) => xy[c + k + 8] - 2 * xy[c + k + 4] + xy[c + k]));
      if (j < 2) vv = Math.max(vv, norm((c) => xy[c + k + 2] - 2 * xy[c + k + 1] + xy[c + k]));
      if (i < 3 && j < 3) uv = Math.max(uv, norm((c) => xy[c + k + 5] - xy[c + k + 4] - xy[c + k + 1] + xy[c + k]));
    }
  }
  return ((Math.max(6.0 * uu, 6.0 * vv) + 9.0 * uv) * h * h) / 4.0 + 1e-9 * (1.0 + Math.max(...xy.map(Math.abs)));
}

/**
 * The samples of a band of pixel rows, and per sample the last face (index into the
 * prepared faces) on which it lies, −1 for none, with its (u, v) there.
 *
 * @typedef {object} Band
 * @property {number} s samples a pixel side
 * @property {number} cols samples a row (width·s)
 * @property {number} row0 the band's first pixel row
 * @property {Float64Array} xs x of each sample column (Python's ``col + (k + ½)/s``)
 * @property {Float64Array} ys y of each of the band's sample rows
 * @property {Int32Array} face
 * @property {Float64Array} u
 * @property {Float64Array} v
 * @property {Uint32Array} stamp ``=== mark``: found on the face being rasterised
 */

/** @type {{face: Int32Array, u: Float64Array, v: Float64Array, stamp: Uint32Array}} */
let pool = { face: new Int32Array(0), u: new Float64Array(0), v: new Float64Array(0), stamp: new Uint32Array(0) };
/** Stamps are ``mark`` for the face being rasterised, so that they never need clearing. */
let mark = 0;

/** Per-sample arrays for ``count`` samples, kept between calls (one drag, many rasters). @param {number} count */
function samples(count) {
  if (pool.face.length < count) {
    pool = { face: new Int32Array(count), u: new Float64Array(count), v: new Float64Array(count), stamp: new Uint32Array(count) };
  }
  return pool;
}

/**
 * How many entries of an ascending array are below ``value`` (or at most it, ``orEqual``).
 *
 * @param {Float64Array} sorted @param {number} value @param {boolean} orEqual
 */
function countBelow(sorted, value, orEqual) {
  let [lo, hi] = [0, sorted.length];
  while (lo < hi) {
    const mid = (lo + hi) >> 1;
    if (sorted[mid] < value || (orEqual && sorted[mid] === value)) lo = mid + 1;
    else hi = mid;
  }
  return lo;
}

const RANGE = new Int32Array(4);

/**
 * The band's sample columns and rows (into RANGE: a0, a1, b0, b1, inclusive) that may lie in
 * the rectangle, within ``lim`` (the face's box): a superset, as each test below is exact.
 *
 * @param {Band} band @param {Int32Array} lim
 * @param {number} x0 @param {number} x1 @param {number} y0 @param {number} y1
 */
function sampleRange(band, lim, x0, x1, y0, y1) {
  const s = band.s;
  RANGE[0] = Math.max(lim[0], Math.floor(x0 * s - 0.5));
  RANGE[1] = Math.min(lim[1], Math.ceil(x1 * s - 0.5));
  RANGE[2] = Math.max(lim[2], Math.floor((y0 - band.row0) * s - 0.5));
  RANGE[3] = Math.min(lim[3], Math.ceil((y1 - band.row0) * s - 0.5));
}

/**
 * Sample ``at`` tried for prepared face q from (u, v): where Newton puts it on the patch,
 * the face and (u, v) are kept (a later face covers an earlier one) and it is stamped
 * found; otherwise another triangle that holds it (where the patch folds) tries again.
 *
 * @param {Prepared} prep @param {number} q @param {Band} band @param {number} at
 * @param {number} a column @param {number} b row @param {number} u @param {number} v
 */
function trySample(prep, q, band, at, a, b, u, v) {
  if (!newton(prep.patch.xy, band.xs[a], band.ys[b], u, v, FOR_COVERAGE)) return;
  band.stamp[at] = mark;
  band.face[at] = q;
  band.u[at] = UV[0];
  band.v[at] = UV[1];
}

const SPAN = new Float64Array(2);

/**
 * Narrow SPAN (dx from, to) to where ``c·dx + k ≥ least``.
 *
 * @param {number} c @param {number} k @param {number} least
 */
function bound(c, k, least) {
  if (c > 0.0) SPAN[0] = Math.max(SPAN[0], (least - k) / c);
  else if (c < 0.0) SPAN[1] = Math.min(SPAN[1], (least - k) / c);
  else if (k < least) SPAN[1] = -Infinity;
}

/**
 * The samples in, or within ``stray`` + the on-patch residual of, one triangle of a (u, v)
 * cell's image. Every point of the patch is that close to a triangle whose (u, v) triangle
 * holds a preimage (the patch strays at most ``stray`` from the triangle's affine map), so
 * these are all the samples that can be on it. A sample farther than ``stray`` inside the
 * triangle's sides is on the patch for certain (the straight homotopy to the affine map keeps
 * the sides off it: the degree stays 1); any other one is tried by Newton from its barycentric
 * (u, v), clamped to the square.
 *
 * @param {Prepared} prep @param {number} q @param {Band} band @param {Int32Array} lim
 * @param {number} pa @param {number} pb @param {number} pc grid indices
 */
function triangle(prep, q, band, lim, pa, pb, pc) {
  const { grid, n, stray } = prep;
  const ax = grid[2 * pa], ay = grid[2 * pa + 1];
  const e1x = grid[2 * pb] - ax, e1y = grid[2 * pb + 1] - ay;
  const e2x = grid[2 * pc] - ax, e2y = grid[2 * pc + 1] - ay;
  const area = e1x * e2y - e1y * e2x;
  if (area === 0.0) return; // a cell on a collapsed edge
  const reach = stray + 1.5 * ON_PATCH_PX; // the residual is a max norm: √2 of it
  sampleRange(band, lim, ax + Math.min(0, e1x, e2x) - reach, ax + Math.max(0, e1x, e2x) + reach,
    ay + Math.min(0, e1y, e2y) - reach, ay + Math.max(0, e1y, e2y) + reach);
  if (RANGE[0] > RANGE[1] || RANGE[2] > RANGE[3]) return;
  const h = 1.0 / (n - 1);
  const ia = Math.floor(pa / n), ib = Math.floor(pb / n), ic = Math.floor(pc / n);
  const ua = ia * h, va = (pa - ia * n) * h;
  const du1 = ib * h - ua, dv1 = (pb - ib * n) * h - va, du2 = ic * h - ua, dv2 = (pc - ic * n) * h - va;
  const inverse = 1.0 / area;
  // a distance d from side i is λ_i = d / height_i = d·|side_i| / |area| (Math.hypot is slow)
  const fx = e2x - e1x, fy = e2y - e1y;
  const side0 = Math.sqrt(fx * fx + fy * fy) * Math.abs(inverse);
  const side1 = Math.sqrt(e2x * e2x + e2y * e2y) * Math.abs(inverse), side2 = Math.sqrt(e1x * e1x + e1y * e1y) * Math.abs(inverse);
  const out0 = -reach * side0 - INSIDE_EPS, out1 = -reach * side1 - INSIDE_EPS, out2 = -reach * side2 - INSIDE_EPS;
  const in0 = stray * side0, in1 = stray * side1, in2 = stray * side2;
  const { xs, ys, stamp, cols, face, u, v, s } = band;
  // along a row λ1 = c1·dx + k1, λ2 = c2·dx + k2, λ0 = 1 − λ1 − λ2: the row's samples to
  // try lie between the bounds of three half-lines
  const c1 = e2y * inverse, c2 = -e1y * inverse;
  for (let b = RANGE[2]; b <= RANGE[3]; b++) {
    const dy = ys[b] - ay;
    const k1 = -dy * e2x * inverse, k2 = dy * e1x * inverse;
    SPAN[0] = -Infinity;
    SPAN[1] = Infinity;
    bound(c1, k1, out1);
    bound(c2, k2, out2);
    bound(-c1 - c2, 1.0 - k1 - k2, out0);
    if (!(SPAN[0] <= SPAN[1])) continue;
    const last = Math.min(RANGE[1], Math.ceil((ax + SPAN[1]) * s - 0.5));
    for (let a = Math.max(RANGE[0], Math.floor((ax + SPAN[0]) * s - 0.5)), at = b * cols + a; a <= last; a++, at++) {
      const dx = xs[a] - ax;
      const l1 = (dx * e2y - dy * e2x) * inverse;
      const l2 = (e1x * dy - e1y * dx) * inverse;
      const l0 = 1.0 - l1 - l2;
      if (l1 < out1 || l2 < out2 || l0 < out0 || stamp[at] === mark) continue;
      const su = ua + l1 * du1 + l2 * du2, sv = va + l1 * dv1 + l2 * dv2;
      if (l0 > in0 && l1 > in1 && l2 > in2) {
        stamp[at] = mark;
        face[at] = q;
        u[at] = su;
        v[at] = sv;
      } else {
        trySample(prep, q, band, at, a, b, clip(su, 0.0, 1.0), clip(sv, 0.0, 1.0));
      }
    }
  }
}

/**
 * Try the band's samples for prepared face q (only those in the net's box, as Python's),
 * triangle by triangle; a sample found on it is not tried again.
 *
 * @param {Prepared} prep @param {number} q @param {Band} band
 */
function scanFace(prep, q, band) {
  const [x0, y0, x1, y1] = prep.box;
  const lim = Int32Array.of(countBelow(band.xs, x0, false), countBelow(band.xs, x1, true) - 1,
    countBelow(band.ys, y0, false), countBelow(band.ys, y1, true) - 1);
  if (lim[0] > lim[1] || lim[2] > lim[3]) return;
  mark += 1;
  if (mark === 0xffffffff) { band.stamp.fill(0); mark = 1; }
  const { n, grid: g } = prep;
  // cells wholly above or below the band's rows, farther than a triangle reaches: nothing to do
  const top = band.ys[lim[2]] - prep.stray - 1.0, bottom = band.ys[lim[3]] + prep.stray + 1.0;
  for (let i = 0; i + 1 < n; i++) {
    for (let j = 0; j + 1 < n; j++) {
      const p = i * n + j;
      const y0c = Math.min(g[2 * p + 1], g[2 * p + 3], g[2 * (p + n) + 1], g[2 * (p + n) + 3]);
      const y1c = Math.max(g[2 * p + 1], g[2 * p + 3], g[2 * (p + n) + 1], g[2 * (p + n) + 3]);
      if (y1c < top || y0c > bottom) continue;
      triangle(prep, q, band, lim, p, p + n, p + n + 1);
      triangle(prep, q, band, lim, p, p + n + 1, p + 1);
    }
  }
}

/**
 * The values at a covered sample into VALUES, at the (u, v) that Newton converges to from
 * where the coverage search stopped (within 1e-5 px of it).
 *
 * @param {Prepared[]} prepared @param {Band} band @param {number} at
 */
function sampleValues(prepared, band, at) {
  const { patch } = prepared[band.face[at]];
  const b = Math.floor(at / band.cols);
  newton(patch.xy, band.xs[at - b * band.cols], band.ys[b], band.u[at], band.v[at], FOR_VALUES);
  valuesAt(patch, UV[0], UV[1]);
}

/**
 * Write the band's pixels: alpha = the covered fraction of the pixel's samples; field,
 * thickness and z those at the centre sample where it is covered, else the mean over the
 * covered samples; ``(0.5, 0.5, 0, 0)`` and depth 0 where none is.
 *
 * @param {Prepared[]} prepared @param {Band} band @param {number} rows @param {Raster} raster
 */
function resolve(prepared, band, rows, { shape, depth, width }) {
  const { s, cols, face, u, v } = band;
  const centre = (s >> 1) * cols + (s >> 1);
  for (let r = 0; r < rows; r++) {
    for (let c = 0; c < width; c++) {
      const base = r * s * cols + c * s;
      const out = (band.row0 + r) * width + c;
      let count = 0;
      let n0 = 0.0, n1 = 0.0, t = 0.0, z = 0.0;
      for (let i = 0; i < s; i++) {
        for (let j = 0, at = base + i * cols; j < s; j++, at++) {
          if (face[at] < 0) continue;
          count += 1;
          if (face[base + centre] >= 0) continue;
          sampleValues(prepared, band, at);
          n0 += VALUES[0];
          n1 += VALUES[1];
          t += VALUES[2];
          z += VALUES[3];
        }
      }
      if (count > 0 && face[base + centre] >= 0) {
        sampleValues(prepared, band, base + centre);
        n0 = VALUES[0];
        n1 = VALUES[1];
        t = VALUES[2];
        z = VALUES[3];
      } else if (count > 0) {
        n0 /= count;
        n1 /= count;
        t /= count;
        z /= count;
      }
      // normal_gl: the one y flip of gl_to_scene (GL's N1 points up, the scene's y down)
      shape[4 * out] = (clip(n0, -1.0, 1.0) + 1.0) / 2.0;
      shape[4 * out + 1] = (clip(-n1, -1.0, 1.0) + 1.0) / 2.0;
      shape[4 * out + 2] = count > 0 ? clip(t, 0.0, 1.0) : 0.0;
      shape[4 * out + 3] = clip(count / (s * s), 0.0, 1.0);
      depth[out] = count > 0 ? z : 0.0;
    }
  }
}

/**
 * A 2-complex as a layer's shape map and depth on a ``width × height`` canvas (``rasterize``).
 *
 * @param {Complex} complex its interchange form, valid (the server validates it); points in
 *   canvas pixels, pixel (row, col) centred at (col + ½, row + ½)
 * @param {number} width in [1, 16384]
 * @param {number} height in [1, 16384]
 * @param {{supersample?: number}} [options] odd, ≥ 1: supersample² samples per pixel give alpha
 * @returns {Raster} shape: RGBA in [0, 1], the default ``normal_gl`` encoding (field
 *   components clipped to [−1, 1]; thickness; alpha = coverage), the values of the last face
 *   covering a pixel's centre, at fringe pixels the mean over the covered samples, elsewhere
 *   (0.5, 0.5, 0, 0); depth: the patch's z where alpha > 0, else 0
 * @throws {Error} a bad size or supersample; a face the rasteriser cannot read (named)
 */
export function rasterize(complex, width, height, { supersample = 5 } = {}) {
  for (const [name, value] of /** @type {const} */ ([['width', width], ['height', height]])) {
    if (!Number.isInteger(value) || value < 1 || value > 16384) throw new Error(`${name}: expected an integer in [1, 16384], got ${repr(value)}`);
  }
  const s = supersample;
  if (!Number.isInteger(s) || s < 1 || s % 2 === 0) throw new Error(`supersample: expected an odd integer ≥ 1, got ${repr(s)}`);
  const corners = defaultCorners(complex);
  /** @type {Prepared[]} */
  const prepared = [];
  complex.faces.forEach((face, f) => { if (face.visible !== false) prepared.push(prepare(facePatch(complex, f, corners[f]))); });
  const raster = { shape: new Float32Array(4 * width * height), depth: new Float32Array(width * height), width, height };
  const cols = width * s;
  const bandRows = Math.max(1, Math.min(height, Math.floor(BAND_SAMPLES / (cols * s))));
  const store = samples(cols * bandRows * s);
  const offsets = Array.from({ length: s }, (_, k) => (k + 0.5) / s);
  const xs = Float64Array.from({ length: cols }, (_, a) => Math.floor(a / s) + offsets[a % s]);
  const ys = new Float64Array(bandRows * s);
  for (let row0 = 0; row0 < height; row0 += bandRows) {
    const rows = Math.min(bandRows, height - row0);
    for (let b = 0; b < rows * s; b++) ys[b] = row0 + Math.floor(b / s) + offsets[b % s];
    /** @type {Band} */
    const band = { ...store, s, cols, row0, xs, ys: ys.subarray(0, rows * s) };
    band.face.fill(-1, 0, rows * s * cols);
    prepared.forEach((prep, q) => scanFace(prep, q, band));
    resolve(prepared, band, rows, raster);
  }
  return raster;
}

/**
 * The depth as 16-bit codes of ``(z − offset)/D``, ``D = max(W, H)``, and the offset (0 when
 * z fits in [0, D]; else the least z) (``depth_png``).
 *
 * @param {Raster} raster alpha is the shape's fourth channel
 * @returns {{codes: Uint16Array, offset: number}}
 * @throws {Error} the depth range exceeds D (no channel value can hold it)
 */
export function depthCodes({ shape, depth, width, height }) {
  const scale = Math.max(width, height);
  let [low, high, any] = [Infinity, -Infinity, false];
  depth.forEach((z, p) => { if (shape[4 * p + 3] > 0.0) [low, high, any] = [Math.min(low, z), Math.max(high, z), true]; });
  if (!any) [low, high] = [0.0, 0.0];
  const offset = low >= 0.0 && high <= scale ? 0.0 : low;
  if (high - low > scale) {
    throw new Error(`depth: z spans ${formatG(high - low)} px, more than the depth channel holds (D = max(W, H) = ${formatG(scale)} px)`);
  }
  // numpy works this in float32 (the depth's dtype; Python floats are weak scalars)
  const f = Math.fround;
  const codes = Uint16Array.from(depth, (z, p) => roundHalfEven(f(clip(shape[4 * p + 3] > 0.0 ? f(f(z - offset) / scale) : 0.0, 0.0, 1.0) * 65535.0)));
  return { codes, offset };
}

/** Python's ``format(x, 'g')``: six significant digits, trailing zeros dropped. @param {number} x */
function formatG(x) {
  const [mantissa, e] = x.toExponential(5).split('e');
  const exponent = Number(e);
  if (exponent >= -4 && exponent < 6) return String(Number(x.toPrecision(6)));
  return `${mantissa.replace(/\.?0+$/, '')}e${exponent < 0 ? '-' : '+'}${String(Math.abs(exponent)).padStart(2, '0')}`;
}
