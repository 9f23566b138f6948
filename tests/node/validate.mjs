#!/usr/bin/env node
// Run the Khronos glTF-Validator on one or more .gltf/.glb files.
//
// Usage: node validate.mjs [--max-issues N] FILE [FILE ...]
//
// Prints one JSON document on stdout:
//   {"validatorVersion": "...", "files": {"<path as given>": {
//       "uri", "mimeType", "validatorVersion",
//       "issues": {"numErrors", "numWarnings", "numInfos", "numHints", "truncated",
//                  "messages": [{"code", "severity", "pointer", "message", "offset"?}]},
//       "info": {...}            // the validator's asset summary (animationCount, ...)
//   }}}
// A file that cannot be read or parsed at all gets {"fatal": "<reason>"} instead.
// Exit code: 0 when every file was validated (whatever it reports), 2 on bad usage,
// 1 when a file could not be validated at all.
// Severity numbers follow the validator: 0 error, 1 warning, 2 info, 3 hint.

import fs from 'node:fs/promises';
import path from 'node:path';
import validator from 'gltf-validator';

function decodeDataUri(uri) {
  const m = /^data:([^,]*?)(;base64)?,(.*)$/s.exec(uri);
  if (!m) throw new Error(`malformed data URI: ${uri.slice(0, 40)}...`);
  const payload = m[3];
  return m[2]
    ? new Uint8Array(Buffer.from(payload, 'base64'))
    : new Uint8Array(Buffer.from(decodeURIComponent(payload), 'latin1'));
}

async function validateFile(file, maxIssues) {
  const abs = path.resolve(file);
  const bytes = new Uint8Array(await fs.readFile(abs));
  const dir = path.dirname(abs);
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(abs),
    maxIssues,
    writeTimestamp: false,
    externalResourceFunction: async (uri) => {
      // The validator decodes data URIs itself in current versions; handle them anyway.
      if (uri.startsWith('data:')) return decodeDataUri(uri);
      const target = path.resolve(dir, decodeURIComponent(uri));
      return new Uint8Array(await fs.readFile(target));
    },
  });
  const issues = report.issues || {};
  return {
    uri: report.uri,
    mimeType: report.mimeType,
    validatorVersion: report.validatorVersion,
    issues: {
      numErrors: issues.numErrors ?? 0,
      numWarnings: issues.numWarnings ?? 0,
      numInfos: issues.numInfos ?? 0,
      numHints: issues.numHints ?? 0,
      truncated: Boolean(issues.truncated),
      messages: (issues.messages || []).map((msg) => {
        const out = {
          code: msg.code,
          severity: msg.severity,
          pointer: msg.pointer ?? null,
          message: msg.message,
        };
        if (msg.offset !== undefined) out.offset = msg.offset;
        return out;
      }),
    },
    info: report.info ?? null,
  };
}

async function main(argv) {
  let maxIssues = 0; // unlimited
  const files = [];
  for (let i = 0; i < argv.length; i++) {
    if (argv[i] === '--max-issues') {
      maxIssues = Number(argv[++i]);
      if (!Number.isInteger(maxIssues) || maxIssues < 0) {
        process.stderr.write('--max-issues needs a non-negative integer\n');
        return 2;
      }
    } else {
      files.push(argv[i]);
    }
  }
  if (files.length === 0) {
    process.stderr.write('usage: node validate.mjs [--max-issues N] FILE [FILE ...]\n');
    return 2;
  }
  const result = { validatorVersion: validator.version(), files: {} };
  let rc = 0;
  for (const file of files) {
    try {
      result.files[file] = await validateFile(file, maxIssues);
    } catch (err) {
      result.files[file] = { fatal: String(err && err.message ? err.message : err) };
      rc = 1;
    }
  }
  process.stdout.write(JSON.stringify(result) + '\n');
  return rc;
}

main(process.argv.slice(2)).then(
  (rc) => {
    process.exitCode = rc;
  },
  (err) => {
    process.stderr.write(`${err && err.stack ? err.stack : err}\n`);
    process.exitCode = 1;
  },
);
