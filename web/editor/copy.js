// @ts-check
// "Make an editable copy" on the share page: the shared document becomes a new document of
// the visitor's own (exported, imported with this browser's token), opened in the editor —
// so that a shared picture can be "continuously enriched by everyone" (the paper).

import { Client } from './api.js';
import { ownToken, rememberToken } from './tokens.js';

/**
 * Wire #make-copy of the share page (the viewer's `src` names the document).
 * @param {Document} page
 */
export function offerCopy(page) {
  const button = /** @type {HTMLButtonElement | null} */ (page.getElementById('make-copy'));
  const said = page.getElementById('copy-said');
  const viewer = page.getElementById('viewer');
  const src = viewer?.getAttribute('src');
  if (!button || !src) return;
  button.addEventListener('click', async () => {
    button.disabled = true;
    if (said) said.textContent = 'Copying…';
    try {
      const client = new Client({ token: ownToken() });
      const response = await fetch(`${src.replace(/\/+$/, '')}/export.mock3d`);
      if (!response.ok) throw new Error(`the document could not be read (HTTP ${response.status})`);
      const copy = await client.importDocument(await response.blob());
      rememberToken(copy.id, copy.token);
      location.assign(`/edit/${copy.id}`);
    } catch (error) {
      if (said) said.textContent = `Not copied: ${error instanceof Error ? error.message : error}`;
      button.disabled = false;
    }
  });
}
