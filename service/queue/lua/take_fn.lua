-- A fragment (not a script by itself), read after lines.lua by take.lua and start.lua.
-- Defines take(node, lease_s, room): claim a job for a node, a lapsed claim before any
--   waiting job. The room channel is told of each job that leaves the queue, for the
--   submissions held on a full one. A takeover issues a new token (see below) and leaves
--   the lines alone. Returns {job, client, token, 1 if a takeover else 0}, or false.

local function take(node, lease_s, room)
  local t = now()
  local lease = t + tonumber(lease_s)
  local lapsed = redis.call('ZRANGEBYSCORE', claims, '-inf', t, 'LIMIT', 0, 1)[1]
  local raw = lapsed and redis.call('HGET', held, lapsed)
  -- A lease without its claim (no script leaves one) would stop every later takeover.
  if lapsed and not raw then redis.call('ZREM', claims, lapsed) end
  if raw then
    -- A new token: the node that stopped answering may yet wake up, and its done or
    -- hand-back must not end the claim that is now another node's.
    local claim = cjson.decode(raw)
    claim.node = node
    local token = tostring(redis.call('INCR', seq))
    redis.call('HDEL', held, lapsed)
    redis.call('ZREM', claims, lapsed)
    redis.call('HSET', held, token, cjson.encode(claim))
    redis.call('ZADD', claims, lease, token)
    return {claim.job, claim.client, token, 1}
  end
  -- Lines come in the order of their first jobs, so among equals the earliest wins; there
  -- are at most as many as jobs wait (PLANNER_JOBS__MAX_QUEUE).
  local found = redis.call('ZRANGE', lines, 0, -1)
  local best, fewest, longest
  for _, client in ipairs(found) do
    local r = tonumber(redis.call('HGET', running, client) or 0)
    local s = tonumber(redis.call('HGET', served, client) or -1)
    if not best or r < fewest or (r == fewest and s < longest) then
      best, fewest, longest = client, r, s
    end
  end
  if not best then return false end
  local job = redis.call('ZRANGE', line_of(best), 0, 0)[1]
  redis.call('ZREM', line_of(best), job)
  redis.call('ZREM', waiting, job)
  redis.call('HINCRBY', running, best, 1)
  redis.call('HSET', served, best, redis.call('INCR', seq))
  relist(best)
  local token = tostring(redis.call('INCR', seq))
  redis.call('HSET', held, token, cjson.encode({job = job, client = best, node = node}))
  redis.call('ZADD', claims, lease, token)
  ring(false)
  redis.call('PUBLISH', room, job)
  return {job, best, token, 0}
end
