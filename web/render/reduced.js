// @ts-check
// A reduced quality level's heights, visibility and AO made ready for the canvas-size shading
// passes: upsampled to the full canvas, or merged for paint to read itself (mirrors
// server/render/reduced.py).

/**
 * @typedef {import('./passes.js').Frame} Frame
 * @typedef {import('./frame.js').Texture} Texture
 * @typedef {import('./frame.js').Framebuffer} Framebuffer
 * @typedef {import('./frame.js').Target} Target
 * @typedef {import('./resolution.js').Resolution} Resolution
 * @typedef {[Resolution, number, Object<string, Texture>]} Reduced a reduced canvas, its scale k
 *   to the full one, and its passes' textures
 */

/** One pass per layer and light row: heights, visibility and AO of `low` (`small`; `k`: its
 *  scale to `full`) at `full`'s size at once (three targets of the heights atlas's size,
 *  added to `owned`; vis and AO use its first light row).
 *  @param {Frame} frame @param {Resolution} full @param {Resolution} low @param {number} k
 *  @param {Object<string, Target>} small @param {number} lightRows
 *  @param {(Texture | Framebuffer)[]} owned @returns {Object<string, Target>} */
export function upsample(frame, full, low, k, small, lightRows, owned) {
  const { width, height } = full;
  const [textures, fbo] = full.target(frame, owned, lightRows, 3);
  for (let index = 0; index < full.layers.length; index += 1) {
    for (let row = 0; row < lightRows; row += 1) {
      const origin = [index * width, row * height];
      const uniforms = {
        u_origin: origin, u_layer: index, u_light: row, u_canvas: [width, height],
        u_small_size: [low.width, low.height], u_k: k,
      };
      const samplers = {
        u_small_heights: small.heights[0][0],
        u_small_vis: small.vis[0][0],
        u_small_ao: small.ao[0][0],
        u_prepared: full.prepared[0][0],
      };
      frame.draw('upsample', fbo, [origin[0], origin[1], width, height], uniforms, samplers);
    }
  }
  return { heights: [[textures[0]], fbo], vis: [[textures[1]], fbo], ao: [[textures[2]], fbo] };
}

/** Each light's heights, visibility and AO of `canvas` in one texture, a row per light
 *  (merge.frag; the extra lights' canvas has no AO), its target added to `owned`.
 *  @param {Frame} frame @param {Resolution} canvas @param {Object<string, Texture>} small
 *  @param {number} rows @param {(Texture | Framebuffer)[]} owned @returns {Texture} */
export function merge(frame, canvas, small, rows, owned) {
  const [textures, fbo] = canvas.target(frame, owned, rows, 1, { linear: true, cleared: false });
  const withAo = 'ao' in small;
  /** @type {Object<string, Texture>} */
  const samplers = { u_small_heights: small.heights, u_small_vis: small.vis };
  samplers.u_small_ao = withAo ? small.ao : small.vis; // not read
  samplers.u_small_prepared = canvas.prepared[0][0];
  frame.draw('merge', fbo, [0, 0, canvas.columns * canvas.width, rows * canvas.height],
    { u_with_ao: withAo ? 1 : 0 }, samplers);
  return textures[0];
}

/** The merged atlases of a frame whose paint reads them, and their uniforms
 *  (lib/upsample.glsl): `rows` light rows, of the `first` canvas alone, or its first and the
 *  rest of the `extra` canvas (without it, the extra lights' uniforms are the first's, not
 *  apart).
 *  @param {Frame} frame @param {number} rows @param {Reduced} first
 *  @param {Reduced | null} extra @param {(Texture | Framebuffer)[]} owned
 *  @returns {[Object<string, Texture>, Object<string, any>]} */
export function merged(frame, rows, first, extra, owned) {
  let [canvas, k, passes] = first;
  const firstAtlas = merge(frame, canvas, passes, extra !== null ? 1 : rows, owned);
  let atlas = firstAtlas;
  if (extra !== null) {
    [canvas, k, passes] = extra;
    atlas = merge(frame, canvas, passes, rows - 1, owned);
  }
  return [{ u_small_merged: firstAtlas, u_extra_merged: atlas },
    { u_extra_size: [canvas.width, canvas.height], u_extra_k: k, u_extra_skip: extra !== null ? 1 : 0 }];
}
