-- UPDATE: set fields of a job that exists (RedisJobStore.update).
-- KEYS: [1] the job's hash.
-- ARGV: field name, JSON value pairs.
-- Returns: 1 if the job exists, else 0.

if redis.call('EXISTS', KEYS[1]) == 0 then return 0 end
redis.call('HSET', KEYS[1], unpack(ARGV))
return 1
