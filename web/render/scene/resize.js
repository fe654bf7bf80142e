// @ts-check
/**
 * Rendering a document at another resolution: scale every length in it; mirrors
 * server/scene/resize.py (scale_lights, resized, scale_document).
 *
 * A document's lengths are canvas pixels (DESIGN.md §1). Scaling the canvas by ``k`` and
 * every length with it (layer positions and scales, base depths, light positions and
 * radii, material distances in pixels) gives the same scene, seen with ``k`` times as many
 * pixels. Slopes (tilt, the field), angles, fractions (``ao_radius``) and ray steps stay.
 * Every function returns new objects and leaves its arguments as they were.
 */

import { repr, roundHalfEven } from './numeric.js';

/** @typedef {import('./model.js').Document} Document */
/** @typedef {import('./model.js').Layer} Layer */
/** @typedef {import('./model.js').Light} Light */
/** @typedef {import('./validate.js').Image} Image */

/**
 * @param {Light} light
 * @param {number} k
 * @returns {Light}
 */
function scaledLight(light, k) {
  // copied field by field (every frame scales its lights: structuredClone costs more)
  if (light.kind === 'directional') {
    return { ...light, direction: [...light.direction], color: [...light.color] };
  }
  const [x, y, z] = light.position;
  return { ...light, color: [...light.color], position: [x * k, y * k, z * k],
    radius_px: light.radius_px * k };
}

/**
 * The layer on a canvas scaled by ``k``: ``P = t + c + R·s·F·(u − c)`` becomes ``k·P``, so
 * the scale becomes ``k·s`` and the offset ``k·t + (k − 1)·c``, with ``c`` the image centre.
 *
 * @param {Layer} layer
 * @param {number} k
 * @param {number} rows
 * @param {number} cols
 * @returns {Layer}
 */
function scaledLayer(layer, k, rows, cols) {
  const copy = structuredClone(layer);
  const { placement, material } = copy;
  return {
    ...copy,
    placement: {
      ...placement,
      x: placement.x * k + ((k - 1.0) * cols) / 2.0,
      y: placement.y * k + ((k - 1.0) * rows) / 2.0,
      scale: placement.scale * k,
    },
    z: layer.z * k,
    material: {
      ...material,
      refraction_gap_px: material.refraction_gap_px * k,
      env_distance_px: material.env_distance_px * k,
    },
  };
}

/**
 * Lights for a canvas scaled by ``k`` (directional lights do not change) (``scale_lights``).
 *
 * @param {Light[]} lights
 * @param {number} k
 * @returns {Light[]}
 */
export function scaleLights(lights, k) {
  return lights.map((light) => scaledLight(light, k));
}

/**
 * The same document on a ``width × height`` canvas (``scale_document``). The scale factor
 * is ``width / canvas.width``; a different ``height`` only changes how much of the scene
 * is seen vertically (null: keep the aspect ratio, rounded half to even as Python does).
 *
 * @param {Document} document
 * @param {number} width
 * @param {number | null} height
 * @param {Map<string, [number, number]>} sizes each layer's shape image size (rows, cols),
 *   by image key (placements are about the layer centre)
 * @returns {Document}
 */
export function scaleDocument(document, width, height, sizes) {
  if (width < 1 || (height !== null && height < 1)) {
    throw new Error(`width, height: expected a positive size, got ${width}×${height ?? 'None'}`);
  }
  const k = width / document.canvas.width;
  const newHeight = height !== null ? height : Math.max(1, roundHalfEven(document.canvas.height * k));
  const layers = document.layers.map((layer) => {
    const key = layer.channels.shape;
    const size = sizes.get(key);
    if (size === undefined) {
      throw new Error(`sizes: the shape size of layer ${repr(layer.id)} (${repr(key)}) is missing`);
    }
    return scaledLayer(layer, k, size[0], size[1]);
  });
  return {
    ...structuredClone(document),
    canvas: { width, height: newHeight },
    lights: scaleLights(document.lights, k),
    layers,
  };
}

/**
 * ``document`` (and replacement ``lights``) for a ``[width, height]`` canvas (``resized``).
 *
 * @param {Document} document
 * @param {Map<string, Image>} images the image table (only the shape images' sizes are read)
 * @param {Light[] | null} lights lights that replace the document's, or null
 * @param {[number, number]} size
 * @returns {{document: Document, lights: Light[] | null}}
 */
export function resized(document, images, lights, size) {
  /** @type {Map<string, [number, number]>} */
  const sizes = new Map();
  for (const layer of document.layers) {
    const image = images.get(layer.channels.shape);
    if (image !== undefined) sizes.set(layer.channels.shape, [image.rows, image.cols]);
  }
  const scaled = scaleDocument(document, size[0], size[1], sizes);
  const k = size[0] / document.canvas.width;
  return { document: scaled, lights: lights === null ? null : scaleLights(lights, k) };
}
