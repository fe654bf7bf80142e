// @ts-check
/**
 * Runs the Python implementation from the JavaScript tests, so that the JS ports are
 * compared with the code they mirror rather than with numbers copied into the tests.
 * Each call starts a Python process (about a second): batch the checks of a test file
 * into one call.
 */

import { execFileSync } from 'node:child_process';
import { fileURLToPath } from 'node:url';

/** The repository root (this file is web/tests/python.js). */
export const ROOT = fileURLToPath(new URL('../../', import.meta.url));

/**
 * Run ``code`` with the repository's Python (``.venv/bin/python -c code``, from the
 * repository root) and return the one JSON value it prints.
 *
 * @param {string} code Python source that prints exactly one JSON value to stdout
 * @returns {any}
 */
export function python(code) {
  const out = execFileSync(`${ROOT}.venv/bin/python`, ['-c', code], {
    cwd: ROOT,
    encoding: 'utf8',
    maxBuffer: 1 << 28,
    stdio: ['ignore', 'pipe', 'pipe'],
  });
  return JSON.parse(out);
}

/**
 * A Python expression for ``value`` (through JSON), to embed test inputs in Python code.
 *
 * @param {unknown} value any JSON value
 * @returns {string}
 */
export function pyValue(value) {
  // a JSON string literal is also a valid Python string literal
  return `__import__('json').loads(${JSON.stringify(JSON.stringify(value))})`;
}
