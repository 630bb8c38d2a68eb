// The service's HTTP API as the page uses it: JSON calls, problem+json errors, job streams.

import { readEvents } from "./sse.js";

const KEY = "planner-api-key";

/**
 * JSON.parse that keeps integers beyond 2^53 (a seed may be up to 2^63) exact, as BigInt,
 * where the browser gives a reviver the source text.
 */
export function parseJson(text) {
  return JSON.parse(text, (key, value, context) => (
    typeof value === "number" && Number.isInteger(value) && !Number.isSafeInteger(value)
      && context && /^-?\d+$/.test(context.source) ? BigInt(context.source) : value));
}

/** JSON.stringify that writes BigInt values as the integers they are. */
export function toJson(value, indent) {
  return JSON.stringify(value, (key, v) => (typeof v === "bigint"
    ? (JSON.rawJSON ? JSON.rawJSON(String(v)) : Number(v)) : v), indent);
}

/** An answer other than success; `problem` is the RFC 9457 document (or one made up). */
export class ApiError extends Error {
  constructor(problem) {
    super(problem.detail);
    this.problem = problem;
  }
}

export function apiKey() {
  return sessionStorage.getItem(KEY) || "";
}

export function setApiKey(key) {
  if (key) sessionStorage.setItem(KEY, key);
  else sessionStorage.removeItem(KEY);
}

function headers(extra = {}) {
  const key = apiKey();
  return key ? { ...extra, Authorization: `Bearer ${key}` } : extra;
}

async function problemOf(response) {
  const text = await response.text();
  try {
    const body = parseJson(text);
    if (body && typeof body.detail === "string") return body;
  } catch {
    // not JSON: a proxy's page, say; its text is still the best detail there is
  }
  return {
    title: response.statusText || "HTTP error",
    status: response.status,
    code: "HTTP_ERROR",
    detail: text.slice(0, 300) || `HTTP ${response.status}`,
  };
}

async function call(method, path, body) {
  const init = { method, headers: headers({ Accept: "application/json" }) };
  if (body !== undefined) {
    init.headers["Content-Type"] = "application/json";
    init.body = toJson(body);
  }
  let response;
  try {
    response = await fetch(path, init);
  } catch (err) {
    throw new ApiError({ title: "Network error", status: 0, code: "NETWORK", detail: String(err) });
  }
  if (!response.ok) throw new ApiError(await problemOf(response));
  return parseJson(await response.text());
}

export const getJson = (path) => call("GET", path);
export const postJson = (path, body) => call("POST", path, body);
export const remove = (path) => call("DELETE", path);

const FINAL = new Set(["result", "error"]);

/**
 * A job's events, from the one after `lastId` to its final `result` or `error`; a dropped
 * connection is resumed with Last-Event-ID, so no event is missed or repeated.
 */
export async function* jobEvents(jobId, signal, lastId = 0) {
  for (let attempt = 0; attempt < 5; attempt += 1) {
    const extra = { Accept: "text/event-stream" };
    if (lastId) extra["Last-Event-ID"] = String(lastId);
    let response;
    try {
      response = await fetch(`/v1/jobs/${encodeURIComponent(jobId)}/events`,
        { headers: headers(extra), signal });
    } catch (err) {
      if (signal.aborted) return;
      await new Promise((done) => setTimeout(done, 500 * (attempt + 1)));
      continue;
    }
    if (!response.ok) throw new ApiError(await problemOf(response));
    try {
      for await (const event of readEvents(response.body)) {
        lastId = Number(event.id);
        attempt = 0;
        yield { ...event, data: parseJson(event.data) };
        if (FINAL.has(event.event)) return;
      }
    } catch (err) {
      if (signal.aborted) return;
      if (err instanceof SyntaxError) throw err;
    }
    await new Promise((done) => setTimeout(done, 500 * (attempt + 1)));
  }
  throw new ApiError({
    title: "Stream lost", status: 0, code: "NETWORK",
    detail: `the event stream of job ${jobId} kept dropping; reload to resume`,
  });
}
