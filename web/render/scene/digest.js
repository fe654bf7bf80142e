// @ts-check
/**
 * CRC-32, for bundle.js's check of each zip member (zipfile checks it in Python). It is
 * written out because fflate's unzipSync does not verify members' CRCs and does not export
 * its own CRC-32, and the browser has none (Node's zlib.crc32 is not there). SHA-256 comes
 * from WebCrypto; PNG chunk CRCs are fast-png's.
 */

const CRC_TABLE = (() => {
  const table = new Uint32Array(256);
  for (let n = 0; n < 256; n++) {
    let c = n;
    for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
    table[n] = c >>> 0;
  }
  return table;
})();

/**
 * CRC-32 of ``bytes`` (zlib.crc32).
 *
 * @param {Uint8Array} bytes
 * @returns {number} an unsigned 32-bit integer
 */
export function crc32(bytes) {
  let c = 0xffffffff;
  for (let i = 0; i < bytes.length; i++) c = CRC_TABLE[(c ^ bytes[i]) & 0xff] ^ (c >>> 8);
  return (c ^ 0xffffffff) >>> 0;
}
