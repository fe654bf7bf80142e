// @ts-check
// What the editor's controls say: a label, a line of help and the slider's range for every
// material parameter and render setting (the server's schema holds the hard limits: a number
// typed outside the slider's range is sent as it is, and the API's answer is the authority).

/**
 * @typedef {{label: string, help: string, kind: 'number' | 'integer' | 'boolean' | 'choice' | 'colour',
 *   range?: [number, number, number], choices?: [string, string][], unit?: string}} Control
 */

/** @type {[string, Control][]} the material, in the order the panel shows it */
export const MATERIAL = [
  ['color', { label: 'Colour', help: 'the base colour where the layer has no painting', kind: 'colour' }],
  ['s0', { label: 'Lit side', help: 's0: how bright the side facing the light is', kind: 'number', range: [-2, 4, 0.01] }],
  ['s1', { label: 'Shade side', help: 's1: how bright the side away from the light is', kind: 'number', range: [-2, 4, 0.01] }],
  ['s2', { label: 'Relief', help: 's2: how strongly the field turns the light (0: flat)', kind: 'number', range: [0, 2, 0.01] }],
  ['n', { label: 'Bands', help: 'n: toon bands of the shading (0: smooth)', kind: 'integer', range: [0, 16, 1] }],
  ['s', { label: 'Band softness', help: 's: how soft the band edges are', kind: 'number', range: [0.01, 1, 0.01] }],
  ['ramp_lo', { label: 'Ramp low', help: 'where the shading ramp starts', kind: 'number', range: [-1, 1, 0.01] }],
  ['ramp_hi', { label: 'Ramp high', help: 'where the shading ramp ends', kind: 'number', range: [-1, 1, 0.01] }],
  ['shadow_tint', { label: 'Shadow tint', help: 'the colour of shadows cast on this layer', kind: 'colour' }],
  ['specular', { label: 'Highlight', help: 'strength of the specular highlight', kind: 'number', range: [0, 2, 0.01] }],
  ['shininess', { label: 'Shininess', help: 'how tight the highlight is', kind: 'number', range: [1, 500, 1] }],
  ['gloss', { label: 'Gloss', help: 'blur of the reflected environment (0: mirror)', kind: 'number', range: [0, 16, 0.1] }],
  ['opacity', { label: 'Opacity', help: 'how much of the layer covers what is behind it', kind: 'number', range: [0, 1, 0.01] }],
  ['reflection', { label: 'Reflection', help: 'what the layer reflects: the field, or a plane', kind: 'choice', choices: [['field', 'Field'], ['plane', 'Plane']] }],
  ['env_distance_px', { label: 'Environment distance', help: 'how far the reflected environment is', kind: 'number', range: [0, 500, 1], unit: 'px' }],
  ['env_slide', { label: 'Environment slide', help: 'how much reflections slide as the shape turns', kind: 'number', range: [0, 2, 0.01] }],
  ['refraction', { label: 'Refraction', help: 'how light bends through the layer', kind: 'choice', choices: [['linear', 'Linear'], ['snell', 'Snell']] }],
  ['refraction_a', { label: 'Refraction amount', help: 'how far what is behind shifts (linear)', kind: 'number', range: [-1, 1, 0.01] }],
  ['ior', { label: 'Index of refraction', help: 'the material\'s index (Snell): glass 1.5, water 1.33', kind: 'number', range: [1, 3, 0.01] }],
  ['refraction_gap_px', { label: 'Refraction gap', help: 'distance to what is seen through the layer', kind: 'number', range: [0, 200, 1], unit: 'px' }],
  ['translucency', { label: 'Translucency', help: 'light passing through thin parts', kind: 'number', range: [0, 4, 0.01] }],
  ['translucency_blur', { label: 'Translucency blur', help: 'how far light spreads inside', kind: 'number', range: [0, 200, 1], unit: 'px' }],
  ['fresnel', { label: 'Fresnel', help: 'how reflection grows at grazing angles', kind: 'choice', choices: [['mock3d', 'mock3d'], ['shapemap', 'Shape map'], ['schlick', 'Schlick']] }],
  ['fresnel_bias', { label: 'Fresnel bias', help: 'reflection facing the viewer', kind: 'number', range: [-1, 1, 0.01] }],
  ['fresnel_beta', { label: 'Fresnel β', help: 'where the Fresnel rise starts', kind: 'number', range: [0, 1, 0.01] }],
  ['fresnel_gamma', { label: 'Fresnel γ', help: 'how steep the Fresnel rise is', kind: 'number', range: [0, 1, 0.01] }],
  ['casts_shadows', { label: 'Casts shadows', help: 'the layer shadows what is below it', kind: 'boolean' }],
  ['receives_shadows', { label: 'Receives shadows', help: 'shadows fall on the layer', kind: 'boolean' }],
  ['receives_ao', { label: 'Ambient occlusion', help: 'creases and contacts darken', kind: 'boolean' }],
];

/** @type {[string, Control][]} the document's render settings */
export const RENDER = [
  ['shadows', { label: 'Shadows', help: 'cast shadows', kind: 'boolean' }],
  ['soft_shadows', { label: 'Soft shadows', help: 'lights with a radius give soft edges', kind: 'boolean' }],
  ['ao', { label: 'Ambient occlusion', help: 'the method', kind: 'choice', choices: [['off', 'Off'], ['horizon', 'Horizon'], ['divergence', 'Divergence'], ['multiscale', 'Multiscale']] }],
  ['ao_radius', { label: 'AO radius', help: 'how far occlusion reaches (a fraction of the canvas)', kind: 'number', range: [0.005, 0.5, 0.005] }],
  ['ao_strength', { label: 'AO strength', help: 'how dark occlusion gets', kind: 'number', range: [0, 4, 0.01] }],
  ['specular', { label: 'Highlights', help: 'specular highlights', kind: 'boolean' }],
  ['reflection', { label: 'Reflection', help: 'reflected environment', kind: 'boolean' }],
  ['refraction', { label: 'Refraction', help: 'what is behind glass bends', kind: 'boolean' }],
  ['layer_order', { label: 'Layer order', help: 'which layer is in front: the list, the depth, or chosen per pixel', kind: 'choice', choices: [['auto', 'Auto'], ['list', 'List'], ['depth', 'Depth']] }],
];

/** The hex form of an RGB triple in [0, 1]. @param {number[]} rgb */
export function hexOf(rgb) {
  return `#${rgb.slice(0, 3).map((v) => Math.round(Math.min(1, Math.max(0, v)) * 255)
    .toString(16).padStart(2, '0')).join('')}`;
}

/** An RGB triple in [0, 1] from `#rrggbb`. @param {string} hex @returns {[number, number, number]} */
export function rgbOf(hex) {
  const m = /^#?([0-9a-f]{2})([0-9a-f]{2})([0-9a-f]{2})$/i.exec(hex);
  if (!m) throw new Error(`not a colour: ${JSON.stringify(hex)}`);
  return /** @type {[number, number, number]} */ (m.slice(1).map((h) => Math.round(parseInt(h, 16) / 255 * 1e4) / 1e4));
}
