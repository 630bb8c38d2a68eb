-- BEAT: a node's heartbeat (RedisQueue.keep), on Redis's clock.
-- Both the node's own key (read by operators) and its expiry in the set of nodes are on
--   Redis's clock, so replicas with skewed clocks agree on who is alive.
-- KEYS: [1] the node's key <prefix>:node:<node> (string), [2] the set of nodes (zset).
-- ARGV: [1] the beat (JSON: processes, busy), [2] its TTL in ms, [3] the node.
-- Returns: 1.

local t = redis.call('TIME')
local now = tonumber(t[1]) + tonumber(t[2]) / 1000000
redis.call('SET', KEYS[1], ARGV[1], 'PX', ARGV[2])
redis.call('ZREMRANGEBYSCORE', KEYS[2], '-inf', now)
redis.call('ZADD', KEYS[2], now + tonumber(ARGV[2]) / 1000, ARGV[3])
redis.call('PEXPIRE', KEYS[2], ARGV[2])
return 1
