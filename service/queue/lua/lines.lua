-- The queue's prelude, read before each queue script (not a script by itself).
-- KEYS[1..9]: waiting (zset), lines (zset), running (hash), served (hash), claims (zset),
--   held (hash), seq (string), doorbell (list), work (hash): see README.md.
-- ARGV[1]: the prefix of a client's line key (<prefix>:line:); line_of(client) is the key.
-- Defines: line_of, now (Redis's clock), forget_if_idle, relist, ring, release.

local waiting, lines, running, served, claims, held, seq, doorbell, work = unpack(KEYS, 1, 9)
local function line_of(client) return ARGV[1] .. client end
local function now()
  local t = redis.call('TIME')
  return tonumber(t[1]) + tonumber(t[2]) / 1000000
end
-- A client with nothing waiting or running keeps no turn here.
local function forget_if_idle(client)
  if not redis.call('ZSCORE', lines, client) and redis.call('HEXISTS', running, client) == 0
  then redis.call('HDEL', served, client) end
end
-- A client's place among the lines is its first waiting job's place.
local function relist(client)
  local first = redis.call('ZRANGE', line_of(client), 0, 0, 'WITHSCORES')
  if first[2] then redis.call('ZADD', lines, first[2], client)
  else redis.call('ZREM', lines, client); forget_if_idle(client) end
end
-- At most one ring per waiting job: a ring left by a job another node took wakes a
-- node once for nothing, and never more often than jobs wait.
local function ring(more)
  if more then redis.call('RPUSH', doorbell, 1) end
  local depth = redis.call('ZCARD', waiting)
  if depth == 0 then redis.call('DEL', doorbell)
  else redis.call('LTRIM', doorbell, -depth, -1) end
end
-- End a claim of this job; the client's running count follows the claims exactly. False
-- if the token holds no claim of it: taken over since (a takeover issues a new token), or
-- a token of before Redis lost its data.
local function release(token, job)
  local raw = redis.call('HGET', held, token)
  if not raw then return false end
  local claim = cjson.decode(raw)
  if claim.job ~= job then return false end
  redis.call('HDEL', held, token)
  redis.call('ZREM', claims, token)
  if redis.call('HINCRBY', running, claim.client, -1) <= 0 then
    redis.call('HDEL', running, claim.client)
  end
  forget_if_idle(claim.client)
  return true
end
