// @ts-check
/**
 * Float64 helpers that reproduce what the Python side computes, bit for bit, where the
 * JavaScript built-ins round differently: numpy's clip, CPython's math.hypot and Python's
 * round. Also the repr used in error messages, so that messages read like the Python ones.
 */

/**
 * numpy's ``clip``: ``min(max(x, lo), hi)`` with ``max(a, b) = a > b ? a : b`` (so
 * ``clip(-0, 0, 1)`` is ``+0``) and NaN passed through.
 *
 * @param {number} x
 * @param {number} lo
 * @param {number} hi
 * @returns {number}
 */
export function clip(x, lo, hi) {
  if (Number.isNaN(x)) return x;
  const up = x > lo ? x : lo;
  return up < hi ? up : hi;
}

/**
 * Python's ``round(x)`` for a float: to the nearest integer, ties to even.
 *
 * @param {number} x
 * @returns {number}
 */
export function roundHalfEven(x) {
  const floor = Math.floor(x);
  const diff = x - floor;
  if (diff < 0.5) return floor;
  if (diff > 0.5) return floor + 1;
  return floor % 2 === 0 ? floor : floor + 1;
}

// Veltkamp's splitter: a*SPLIT splits a double into two 26-bit halves, so products of
// halves are exact and x*x can be written as hi + lo exactly (what fma gives CPython).
const SPLIT = 134217729; // 2**27 + 1
const DBL_MIN = 2.2250738585072014e-308;

/**
 * ``x * y`` as an exact sum ``[hi, lo]`` (Dekker's product).
 *
 * @param {number} x
 * @param {number} y
 * @returns {[number, number]}
 */
function exactProduct(x, y) {
  const hi = x * y;
  const cx = SPLIT * x;
  const xh = cx - (cx - x);
  const xl = x - xh;
  const cy = SPLIT * y;
  const yh = cy - (cy - y);
  const yl = y - yh;
  const lo = xl * yl - (((hi - xh * yh) - xl * yh) - xh * yl);
  return [hi, lo];
}

/**
 * The exponent ``e`` of ``frexp(x)``: ``x = m·2**e`` with ``m`` in [0.5, 1), for x > 0 normal.
 *
 * @param {number} x
 * @returns {number}
 */
function frexpExponent(x) {
  let e = Math.floor(Math.log2(x)) + 1;
  // log2 may be off by one next to powers of two; 2**-e is exact in the normal range
  if (x * 2 ** -e >= 1) e += 1;
  if (x * 2 ** -e < 0.5) e -= 1;
  return e;
}

/**
 * CPython's ``math.hypot(x, y)`` (``vector_norm`` of Modules/mathmodule.c): the root of
 * an exactly accumulated sum of squares with one differential correction, correctly
 * rounded in nearly all cases (``Math.hypot`` is not, so the two can differ in the last bit).
 *
 * @param {number} x
 * @param {number} y
 * @returns {number}
 */
export function hypot(x, y) {
  const ax = Math.abs(x);
  const ay = Math.abs(y);
  if (ax === Infinity || ay === Infinity) return Infinity;
  if (Number.isNaN(ax) || Number.isNaN(ay)) return NaN;
  const max = ax > ay ? ax : ay;
  if (max === 0) return max;
  if (max < 2 ** -1024) {
    // frexp's exponent below -1023 (tiny subnormals): scale up first, as CPython does
    return DBL_MIN * hypot(ax / DBL_MIN, ay / DBL_MIN);
  }
  const e = frexpExponent(max);
  const scale = 2 ** -e;
  let csum = 1.0;
  let frac1 = 0.0;
  let frac2 = 0.0;
  for (const value of [ax, ay]) {
    const v = value * scale;
    const [hi, lo] = exactProduct(v, v);
    const sum = csum + hi;
    frac2 += (csum - sum) + hi;
    csum = sum;
    frac1 += lo;
  }
  let h = Math.sqrt(csum - 1.0 + (frac1 + frac2));
  const [hi, lo] = exactProduct(-h, h);
  const sum = csum + hi;
  frac2 += (csum - sum) + hi;
  csum = sum;
  frac1 += lo;
  const residual = csum - 1.0 + (frac1 + frac2);
  h += residual / (2.0 * h);
  return h / scale;
}

/**
 * Python's ``math.radians``.
 *
 * @param {number} degrees
 * @returns {number}
 */
export function radians(degrees) {
  return degrees * (Math.PI / 180.0);
}

/**
 * A float as Python's ``repr`` writes it: ``1.0``, ``0.5``, ``1e-07``, ``1e+16``, ``inf``.
 *
 * @param {number} value
 * @returns {string}
 */
export function floatRepr(value) {
  if (Number.isNaN(value)) return 'nan';
  if (!Number.isFinite(value)) return value > 0 ? 'inf' : '-inf';
  if (value === 0) return Object.is(value, -0) ? '-0.0' : '0.0';
  // the shortest round-trip digits, as both languages choose them, laid out as Python does
  const [mantissa, exponentText] = Math.abs(value).toExponential().split('e');
  const exponent = Number(exponentText);
  const digits = mantissa.replace('.', '');
  const sign = value < 0 ? '-' : '';
  if (exponent < -4 || exponent >= 16) {
    const rest = digits.slice(1);
    const e = `${exponent < 0 ? '-' : '+'}${String(Math.abs(exponent)).padStart(2, '0')}`;
    return `${sign}${digits[0]}${rest ? `.${rest}` : ''}e${e}`;
  }
  if (exponent < 0) return `${sign}0.${'0'.repeat(-exponent - 1)}${digits}`;
  const whole = digits.slice(0, exponent + 1).padEnd(exponent + 1, '0');
  const fraction = digits.slice(exponent + 1);
  return `${sign}${whole}.${fraction || '0'}`;
}

/**
 * A value as Python's ``repr`` writes it in the messages this port mirrors (strings in
 * quotes, ``None`` for null); other values as JSON.
 *
 * @param {unknown} value
 * @returns {string}
 */
export function repr(value) {
  if (value === null || value === undefined) return 'None';
  if (typeof value === 'string') {
    const quote = value.includes("'") && !value.includes('"') ? '"' : "'";
    const body = value.replaceAll('\\', '\\\\').replaceAll(quote, `\\${quote}`);
    return `${quote}${body}${quote}`;
  }
  if (typeof value === 'boolean') return value ? 'True' : 'False';
  if (typeof value === 'number') return String(value);
  return JSON.stringify(value) ?? String(value);
}
