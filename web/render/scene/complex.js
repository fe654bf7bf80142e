// @ts-check
/**
 * A 2-complex in its interchange form (server/scene/complex.py; docs/complex.md): what the
 * page needs of it beyond the server's validation, which it assumes: which way each of a
 * face's edges runs (face_corners).
 */

/** @typedef {{vector: number[], thickness?: number}} Corner a corner as the JSON has it */
/** @typedef {{edges: number[], visible?: boolean, corners?: Corner[] | null, interior?: number[] | null}} Face */
/** @typedef {{format?: string, version?: number, points: number[][], edges: {points: number[]}[], faces: Face[]}} Complex */

/**
 * Face ``f``'s corner vertices (corner k at the start of edge k as the face runs it) and
 * per edge whether the face runs it backwards (``face_corners``).
 *
 * @param {Complex} complex
 * @param {number} f
 * @returns {{corners: number[], reversed: boolean[]}}
 */
export function faceCorners(complex, f) {
  const face = complex.faces[f];
  checkFace(complex, f);
  const ends = face.edges.map((e) => [complex.edges[e].points[0], complex.edges[e].points[3]]);
  // edge 0 starts at the end it does not share with edge 1 (either, when both are shared)
  const [a0, b0] = ends[0];
  let at;
  /** @type {boolean[]} */
  const reversed = [];
  if (ends[1].includes(b0)) [at, reversed[0]] = [b0, false];
  else if (ends[1].includes(a0)) [at, reversed[0]] = [a0, true];
  else throw new Error(`faces[${f}].edges[1]: edge ${face.edges[1]} shares no end with edge ${face.edges[0]}`);
  const start = reversed[0] ? b0 : a0;
  const corners = [start];
  for (let k = 1; k < 4; k++) {
    const [a, b] = ends[k];
    if (a === at) [reversed[k], at] = [false, b];
    else if (b === at) [reversed[k], at] = [true, a];
    else throw new Error(`faces[${f}].edges[${k}]: edge ${face.edges[k]} does not start where edge ${face.edges[k - 1]} ends (point ${at})`);
    corners.push(reversed[k] ? b : a);
  }
  if (at !== start) {
    throw new Error(`faces[${f}]: its edges do not close (edge ${face.edges[3]} ends at point ${at}, the face starts at point ${start})`);
  }
  return { corners, reversed };
}

/**
 * What the rasteriser needs of face ``f`` beyond the server's validation (which it assumes):
 * four edges and points that exist, finite coordinates.
 *
 * @param {Complex} complex
 * @param {number} f
 */
function checkFace(complex, f) {
  const face = complex.faces[f];
  if (!face || !Array.isArray(face.edges) || face.edges.length !== 4) throw new Error(`faces[${f}]: expected four edges`);
  const ids = face.edges.flatMap((e, k) => {
    const edge = complex.edges[e];
    if (!edge || edge.points?.length !== 4) throw new Error(`faces[${f}].edges[${k}]: edge ${e} does not exist or is not four points`);
    return edge.points;
  });
  for (const p of [...ids, ...(face.interior ?? [])]) {
    const point = complex.points[p];
    if (!point || point.length !== 3 || !point.every(Number.isFinite)) throw new Error(`faces[${f}]: point ${p} is not three finite numbers`);
  }
  if (face.corners && face.corners.length !== 4) throw new Error(`faces[${f}].corners: expected four corners`);
}
