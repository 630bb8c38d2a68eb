-- A fragment (not a script by itself), read by add.lua and by the queue's put.lua.
-- The queue's admission runs it in the same script as its counts, so a refused job leaves
--   no trace of it.
-- Defines keep_job(job, listing, id, at): writes the job's hash and, unless listing is '',
--   its place in its client's listing (a zset, by creation time), both for the safety TTL.
--   ARGV from at: [at] the safety TTL in s, [at+1] the job's creation time, [at+2..] its
--   fields (name, JSON value pairs).

local function keep_job(job, listing, id, at)
  redis.call('HSET', job, unpack(ARGV, at + 2))
  redis.call('EXPIRE', job, ARGV[at])
  if listing ~= '' then
    redis.call('ZADD', listing, ARGV[at + 1], id)
    -- Outlives each of its jobs; a client gone that long leaves nothing.
    redis.call('EXPIRE', listing, ARGV[at])
  end
end
