// @ts-check
// What the GPU path can render, checked before any GL work (mirrors server/render/limits.py).

export const MAX_LAYERS = 8;
export const MAX_LIGHTS = 4;
export const MAX_RAYS = 32;

/** A document needs more than the GPU path supports (layers, lights, rays, size). */
export class GPULimitError extends Error {
  /** @param {string} message */
  constructor(message) {
    super(message);
    this.name = 'GPULimitError';
  }
}

/**
 * Refuse what the GPU path cannot do, naming the limit.
 * @param {import('./scene/model.js').Document} document
 * @param {import('./scene/model.js').Light[]} lights
 * @param {number} maxTexture
 */
export function checkLimits(document, lights, maxTexture) {
  const layers = document.layers.filter((layer) => layer.visible);
  if (layers.length > MAX_LAYERS) {
    throw new GPULimitError(
      `layers: the GPU path renders at most ${MAX_LAYERS} visible layers, got ${layers.length}`);
  }
  if (lights.length > MAX_LIGHTS) {
    throw new GPULimitError(
      `lights: the GPU path renders at most ${MAX_LIGHTS} lights, got ${lights.length}`);
  }
  if (document.render.soft_shadows && document.render.soft_shadow_rays > MAX_RAYS) {
    throw new GPULimitError(`render.soft_shadow_rays: the GPU path traces at most ${MAX_RAYS} ` +
      `rays, got ${document.render.soft_shadow_rays}`);
  }
  const { width, height } = document.canvas;
  const atlas = [Math.max(1, layers.length) * width, Math.max(1, lights.length) * height];
  if (Math.max(...atlas) > maxTexture) {
    throw new GPULimitError(`canvas: ${width}×${height} with ${layers.length} layers and ` +
      `${lights.length} lights needs ${atlas[0]}×${atlas[1]} textures; this GPU allows ${maxTexture}`);
  }
}
