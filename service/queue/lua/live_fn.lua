-- A fragment (not a script by itself): the heartbeats of live nodes.
-- A range of the set of nodes, never a SCAN of the keyspace.
-- Defines live(nodes, prefix): nodes is the set of nodes (zset, node -> expiry on Redis's
--   clock), prefix that of node keys (<prefix>:node:). Drops the expired nodes from the set
--   and returns the beats of the others (MGET: nil for a key that expired first).

local function live(nodes, prefix)
  local t = redis.call('TIME')
  local now = tonumber(t[1]) + tonumber(t[2]) / 1000000
  redis.call('ZREMRANGEBYSCORE', nodes, '-inf', now)
  local found = redis.call('ZRANGEBYSCORE', nodes, now, '+inf')
  if #found == 0 then return {} end
  for i, node in ipairs(found) do found[i] = prefix .. node end
  return redis.call('MGET', unpack(found))
end
